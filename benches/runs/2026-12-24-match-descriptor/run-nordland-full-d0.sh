#!/bin/sh
# Full Nordland at the defaults (hog:64x48, --sequence auto): the wall time beside D5 in the same session.
B=target/release/l1place; N=/work/shared/datasets/nordland; O=benches/runs/2026-12-24-match-descriptor/nordland-full.txt
start=$(date +%s)
{ echo "== nordland-full K=auto --descriptor hog:64x48 (today's default; wall time beside D5; $(uptime | sed 's/.*load/load/'))"
  $B match --reference $N/summer --query $N/winter --gt aligned:2 --method both --out /tmp/r24md/nordfull0 2>&1 | grep -v "outputs in"
  echo "  wall $(( $(date +%s) - start )) s"; } >> $O
