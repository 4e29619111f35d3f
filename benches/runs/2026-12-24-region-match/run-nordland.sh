#!/bin/sh
# Nordland, first 600 frames of each season (summer reference, winter query, --gt aligned:2):
# one atom per place (today's default) and --regions, single image and auto; reported only.
B=${L1PLACE_BIN:-target/release/l1place}
N=${N:-/work/shared/datasets/nordland}
O=benches/runs/2026-12-24-region-match/nordland-first-600.txt
for s in summer winter; do ls $N/$s | sort -V | head -600 | sed "s|^|$N/$s/|" > /tmp/nord-$s-600.txt; done
for k in 1 auto; do
  for a in "" "--descriptor hog:160x88 --regions 7x1 --evidence positive" "--regions 2x0 --evidence positive"; do
    { echo "== nordland-first-600 K=$k $a"
      $B match --reference /tmp/nord-summer-600.txt --query /tmp/nord-winter-600.txt --gt aligned:2 \
        --method both --sequence $k $a --out /tmp/r24/nord 2>&1 | grep -v "outputs in"; } >> $O
  done
done
