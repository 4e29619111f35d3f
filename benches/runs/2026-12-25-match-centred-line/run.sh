#!/bin/sh
# Decision 24-match-centred-line: `match --method both` at every default with today's binary
# ($TODAY) and the candidate's ($CAND), one set after the other, outputs in /tmp/cl-{today,cand}-NAME,
# then compare.py per set. SETS=choice | held | full. Lists: make-sets.py (held) and, for the
# choice sets, the scripts named in ../2026-12-25-match-fine-slopes/run.sh.
TODAY=${TODAY:-/tmp/l1place-today}
CAND=${CAND:-target/release/l1place}
G=${GARDENS:-/work/shared/datasets/gardens-point}
N=${N:-/work/shared/datasets/nordland}
C=/tmp/select-corridor
HERE=$(dirname $0)
run() { # name, reference, query, gt
  for v in today cand; do
    [ $v = today ] && B=$TODAY || B=$CAND
    /usr/bin/time -f "$1 $v wall %e s" $B match --reference $2 --query $3 --gt $4 --method both \
      --out /tmp/cl-$v-$1 2>&1 | grep -E "wall|pace:|sequence auto" | sed "s/^/  $1 $v: /"
  done
  python3 $HERE/compare.py $1 /tmp/cl-today-$1 /tmp/cl-cand-$1 $4
}
list() { run $1 /tmp/$1-ref.txt /tmp/$1-query.txt /tmp/$1-gt.csv; }
case ${SETS:-choice} in
choice)
  list third; list speed10; list speed20; list slow10
  for s in gp109 gp114 gp092 gpsw109; do list $s; done
  run gardens $G/reference $G/query $G/gt_pairs.csv
  run swap $G/query $G/reference /tmp/gp-swap/gt_pairs.csv
  run shuffled $G/reference /tmp/gp-shuffled/query /tmp/gp-shuffled/gt_pairs.csv
  run corridor $C/ref.txt $C/query.txt $C/gt.csv
  for s in nord16 nordref12 nordsw9 gp20 gpswref14 gpsw8 gpref6 corrsw; do list $s; done ;;
held)
  for s in nordA nordB nordC nordD gpA gpB gpC gpD gpmid corrA corrB; do list $s; done ;;
full)
  run full $N/summer $N/winter aligned:2
  run full-swapped $N/winter $N/summer aligned:2 ;;
esac
