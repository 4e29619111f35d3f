#!/bin/sh
# Nordland, first 600 frames of each season (summer reference, winter query, --gt aligned:2):
# today's default (re-measured) and the named candidate, --method both, --sequence 1 and auto.
# Usage: run-nordland-600.sh NAME [match options...]   (NAME C0-today with no options)
B=${L1PLACE_BIN:-target/release/l1place}
N=${N:-/work/shared/datasets/nordland}
O=benches/runs/2026-12-24-match-fusion/nordland-first-600.txt
for s in summer winter; do ls $N/$s | sort -V | head -600 | sed "s|^|$N/$s/|" > /tmp/fuse-nord-$s-600.txt; done
name=$1; shift
for k in 1 auto; do
  { echo "== $name K=$k $*"
    /usr/bin/time -f "wall %e s" $B match --reference /tmp/fuse-nord-summer-600.txt \
      --query /tmp/fuse-nord-winter-600.txt --gt aligned:2 --method both --sequence $k "$@" \
      --out /tmp/fuse-nord 2>&1 | grep -v "outputs in"; } >> $O
done
