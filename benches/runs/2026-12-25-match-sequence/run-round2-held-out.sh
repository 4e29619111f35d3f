#!/bin/sh
# Decision 24-match-sequence-length, round 2, held out: (K, S) = (20, 1) today and the pick
# (40, 1.25) on the Nordland speed stretches (make-speed.py 2001 3200 7 speed7, ... 4 speed4),
# gardens-point, gardens-point swapped, the corridor laps (--sequence K, the route test's
# choice on a route) and gardens-point shuffled (--sequence auto: must choose K = 1).
# Lists: ../2026-12-25-match-select/make-sets.py and run-corridor-laps.sh.
B=${L1PLACE_BIN:-target/release/l1place}
G=${GARDENS:-/work/shared/datasets/gardens-point}
C=/tmp/select-corridor
run() { # name, reference, query, gt, args...
  name=$1; r=$2; q=$3; t=$4; shift 4
  echo "== $name $*"
  $B match --reference $r --query $q --gt $t --method both "$@" --out /tmp/mseq-h2 2>&1 \
    | grep -E "recall@1|sequence auto" | sed 's/ms\/frame.*|/|/; s/R@5.*//'
}
for ks in "20 1" "40 1.25"; do
  set -- $ks; k=$1; s=$2
  for sp in speed7 speed4; do
    run $sp /tmp/$sp-ref.txt /tmp/$sp-query.txt /tmp/$sp-gt.csv --sequence $k --max-slope $s --fuse none
  done
  run gardens $G/reference $G/query $G/gt_pairs.csv --sequence $k --max-slope $s
  run swap $G/query $G/reference /tmp/gp-swap/gt_pairs.csv --sequence $k --max-slope $s
  run corridor $C/ref.txt $C/query.txt $C/gt.csv --sequence $k --max-slope $s
  run shuffled $G/reference /tmp/gp-shuffled/query /tmp/gp-shuffled/gt_pairs.csv --sequence auto --max-slope $s
done
