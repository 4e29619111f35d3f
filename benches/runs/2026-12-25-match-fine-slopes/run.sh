#!/bin/sh
# Decision 24-match-fine-slopes: `match --method both` at every default over the sets named in
# $SETS (choice, held = lists + full), with the binary $B; one block per set (the recall@1 lines and the
# route line). Lists: make-sets.py, ../2026-12-25-match-sequence/make-speed.py (speed20, slow10),
# the probe lists of ../2026-12-25-match-sequence-pace (gp109, gp114, gp092, gpsw109),
# ../2026-12-25-match-select (gp-swap, gp-shuffled, select-corridor).
B=${B:-target/release/l1place}
G=${GARDENS:-/work/shared/datasets/gardens-point}
N=${N:-/work/shared/datasets/nordland}
C=/tmp/select-corridor
run() { # name, reference, query, gt
  echo "== $1"
  /usr/bin/time -f "  wall %e s" $B match --reference $2 --query $3 --gt $4 --method both \
    --out /tmp/fine-$1 2>&1 | grep -E "recall@1|sequence auto|pace|wall" | sed 's/ms\/frame.*|/|/; s/R@5.*//'
}
list() { run $1 /tmp/$1-ref.txt /tmp/$1-query.txt /tmp/$1-gt.csv; }
case ${SETS:-choice} in
choice)
  list third; list speed10; list speed20; list slow10
  for s in gp109 gp114 gp092 gpsw109; do list $s; done
  run gardens $G/reference $G/query $G/gt_pairs.csv
  run swap $G/query $G/reference /tmp/gp-swap/gt_pairs.csv
  run shuffled $G/reference /tmp/gp-shuffled/query /tmp/gp-shuffled/gt_pairs.csv
  run corridor $C/ref.txt $C/query.txt $C/gt.csv ;;
held) # lists then full; `lists` and `full` run each half alone (full timed on an idle machine)
  SETS=lists sh $0; SETS=full sh $0 ;;
lists)
  for s in nord16 nordref12 nordsw9 gp20 gpswref14 gpsw8 gpref6 corrsw; do list $s; done ;;
full)
  run full $N/summer $N/winter aligned:2
  run full-swapped $N/winter $N/summer aligned:2 ;;
esac
