#!/bin/sh
# Nordland, first 600 frames of each season (summer reference, winter query, --gt aligned:2):
# the check of rule 3, each descriptor given at --sequence 1 and auto; lines appended to nordland-first-600.txt.
B=${L1PLACE_BIN:-target/release/l1place}
N=${N:-/work/shared/datasets/nordland}
O=benches/runs/2026-12-24-match-descriptor/nordland-first-600.txt
for s in summer winter; do ls $N/$s | sort -V | head -600 | sed "s|^|$N/$s/|" > /tmp/nord-$s-600.txt; done
for d in "$@"; do
  for k in 1 auto; do
    { echo "== nordland-first-600 K=$k --descriptor $d"
      "$B" match --reference /tmp/nord-summer-600.txt --query /tmp/nord-winter-600.txt --gt aligned:2 \
        --method both --sequence $k --descriptor "$d" --out /tmp/r24md/nord 2>&1 | grep -v "outputs in"; } >> $O
  done
done
