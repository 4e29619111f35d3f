#!/bin/sh
# usage: run.sh SET NAME ARGS... — one `l1place match --regions 7x1` run (hog:160x88, positive
# evidence, both methods, single image unless ARGS say otherwise) on SET's reference/, query/ and
# gt_pairs.csv; summary lines appended to benches/runs/2026-12-24-region-weights/NAME-of-SET.txt.
# SET is gardens-point, or /tmp/gp2 built by subset.sh (every 2nd query, renumbered).
set -e
B=${L1PLACE_BIN:-target/release/l1place}
set_dir=$1; name=$2; shift 2
log=benches/runs/2026-12-24-region-weights/$(basename "$set_dir").txt
{ echo "== $name: $*"; "$B" match --reference "$set_dir/reference" --query "$set_dir/query" \
    --gt "$set_dir/gt_pairs.csv" --method both --descriptor hog:160x88 --regions 7x1 \
    --evidence positive --out "/tmp/r24w/$name" "$@" 2>&1 | grep -v "outputs in"; } >> "$log"
