#!/bin/sh
# The 16 synthetic runs of the addendum at the defaults (--method both), plus each world's truth
# (poses, places, twins) from the study binary synthetic_world. OUT holds the run folders.
# B = the l1place binary, W = the synthetic_world binary (defaults: this worktree's release builds).
set -e
HERE=$(cd "$(dirname "$0")" && pwd)
ROOT="$HERE/../../../.."
B=${B:-$ROOT/target/release/l1place}
W=${W:-$ROOT/target/release/synthetic_world}
OUT=${OUT:-/tmp/synfp}
mkdir -p "$OUT"
run() { # name seed density [extra args]
  name=$1 seed=$2 density=$3; shift 3
  "$W" "$seed" "$density" > "$OUT/world_$name.csv"
  "$B" loops synthetic --seed "$seed" --density "$density" --method both --json \
    --out "$OUT/run_$name" "$@" > "$OUT/run_$name.json"
}
for s in 9 10 11 12 2014; do for d in 1 2 4; do run "s$s-d$d" $s $d; done; done
run s8-d2-thumb 8 2 --descriptor thumb:8x6
