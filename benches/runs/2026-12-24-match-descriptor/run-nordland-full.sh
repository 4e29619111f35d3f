#!/bin/sh
# Full Nordland (3,576 winter queries against 3,576 summer references, --gt aligned:2), each
# descriptor given at --sequence auto and 1, with the wall time; lines appended to nordland-full.txt.
B=${L1PLACE_BIN:-target/release/l1place}
N=${N:-/work/shared/datasets/nordland}
O=benches/runs/2026-12-24-match-descriptor/nordland-full.txt
for d in "$@"; do
  for k in auto 1; do
    start=$(date +%s)
    { echo "== nordland-full K=$k --descriptor $d ($(uptime | sed 's/.*load/load/'))"
      "$B" match --reference $N/summer --query $N/winter --gt aligned:2 \
        --method both --sequence $k --descriptor "$d" --out /tmp/r24md/nordfull 2>&1 | grep -v "outputs in"
      echo "  wall $(( $(date +%s) - start )) s"; } >> $O
  done
done
