#!/bin/sh
# Decision 24-match-sequence-pace, held out: today's auto (K = 20 on a route: `--sequence 20`)
# against the rule (`--sequence auto`, K from the pace), `--method both`. Lists:
# ../2026-12-25-match-sequence/make-speed.py 1201 2000 20 speed20, ... 13 speed13,
# SIDE=reference ... 3201 3576 10 slow10; ../2026-12-25-match-select/make-sets.py and
# run-corridor-laps.sh for gp-swap, gp-shuffled and the corridor laps.
B=${L1PLACE_BIN:-target/release/l1place}
G=${GARDENS:-/work/shared/datasets/gardens-point}
N=${N:-/work/shared/datasets/nordland}
C=/tmp/select-corridor
run() { # name, reference, query, gt, args...
  name=$1; r=$2; q=$3; t=$4; shift 4
  echo "== $name $*"
  $B match --reference $r --query $q --gt $t --method both "$@" --out /tmp/mpace-h 2>&1 \
    | grep -E "recall@1|sequence auto|pace" | sed 's/ms\/frame.*|/|/; s/R@5.*//'
}
for k in 20 auto; do
  run nordland-swapped $N/winter $N/summer aligned:2 --sequence $k --fuse none
  for sp in speed20 speed13 slow10; do
    run $sp /tmp/$sp-ref.txt /tmp/$sp-query.txt /tmp/$sp-gt.csv --sequence $k --fuse none
  done
  run gardens $G/reference $G/query $G/gt_pairs.csv --sequence $k
  run swap $G/query $G/reference /tmp/gp-swap/gt_pairs.csv --sequence $k
  run corridor $C/ref.txt $C/query.txt $C/gt.csv --sequence $k
done
run shuffled $G/reference /tmp/gp-shuffled/query /tmp/gp-shuffled/gt_pairs.csv --sequence auto
