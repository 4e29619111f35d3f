#!/bin/sh
# Decision 24-match-sequence-pace: the two held-out sets whose pace (1.050, 0.950) lay exactly
# 0.05 from slope 1, where the first held-out binary's floor(2/0.05) rounded to 39, re-run with
# the rule as written (40); then the full Nordland at every default, timed, for rule (d).
B=${L1PLACE_BIN:-target/release/l1place}
G=${GARDENS:-/work/shared/datasets/gardens-point}
N=${N:-/work/shared/datasets/nordland}
for set in "speed20 /tmp/speed20-ref.txt /tmp/speed20-query.txt /tmp/speed20-gt.csv --fuse none" \
           "swap $G/query $G/reference /tmp/gp-swap/gt_pairs.csv"; do
  set -- $set; name=$1; shift
  echo "== $name auto $4"
  $B match --reference $1 --query $2 --gt $3 --method both $4 $5 --out /tmp/mpace-x 2>&1 \
    | grep -E "recall@1|sequence auto" | sed 's/ms\/frame.*|/|/; s/R@5.*//'
done
echo "== full Nordland, every default"
/usr/bin/time -f "wall %e s" $B match --reference $N/summer --query $N/winter --gt aligned:2 --method both \
  --out /tmp/mpace-full 2>&1 | grep -E "recall@1|sequence auto|fus|wall" | sed 's/R@5.*//'
