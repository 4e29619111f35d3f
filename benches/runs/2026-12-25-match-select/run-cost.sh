#!/bin/sh
# Decision 24-match-select-default, rule 2: full Nordland at match's own defaults (ℓ1 only,
# --sequence auto), today's (--fuse none) and the pick (ARGS), alternated ROUNDS times; wall,
# user and sys seconds and the load before each run, appended to cost-full-nordland.txt.
B=${L1PLACE_BIN:-target/release/l1place}
N=${N:-/work/shared/datasets/nordland}
O=$(dirname "$0")/cost-full-nordland.txt
for i in $(seq 1 "${ROUNDS:-2}"); do
  for which in today pick; do
    args="--fuse none"; [ $which = pick ] && args="$ARGS"
    load=$(uptime | sed 's/.*load average: //')
    /usr/bin/time -f "%e %U %S" -o /tmp/select-cost.time $B match --reference $N/summer \
      --query $N/winter --gt aligned:2 $args --out /tmp/select-cost > /tmp/select-cost.txt 2>&1
    echo "$which ($args) round $i: wall/user/sys $(cat /tmp/select-cost.time) s; load before $load; $(grep -o 'recall@1 [0-9.]*' /tmp/select-cost.txt | head -1)" >> $O
  done
done
