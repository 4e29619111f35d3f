#!/bin/sh
# Nordland first 600 (as run-nordland.sh): the opt-in pick, per-region code over the top 10.
B=${L1PLACE_BIN:-target/release/l1place}
O=benches/runs/2026-12-24-region-match/nordland-first-600.txt
for k in 1 auto; do
  a="--descriptor hog:160x88 --regions 7x1 --region-atoms regions --region-candidates 10 --evidence positive"
  { echo "== nordland-first-600 K=$k $a"
    $B match --reference /tmp/nord-summer-600.txt --query /tmp/nord-winter-600.txt --gt aligned:2 \
      --method l1 --sequence $k $a --out /tmp/r24/nord 2>&1 | grep -v "outputs in"; } >> $O
done
