#!/bin/sh
# The Nordland walks of decision 23-loop-atoms round 5 into DIR (default /tmp/r5): choice walks
# (1–600, 1201–1800, 3001–3576) and held-out walks (601–1200, 1801–2400, 2401–3000), each season.
D=${L1PLACE_DATA:-/work/shared/datasets}; O=${1:-/tmp/r5}; mkdir -p $O
for season in summer winter; do
  for span in 1,600 1201,1800 3001,3576; do ls $D/nordland/$season/* | sort | sed -n ${span}p > $O/walk-choice-$season-${span%,*}.txt; done
  for span in 601,1200 1801,2400 2401,3000; do ls $D/nordland/$season/* | sort | sed -n ${span}p > $O/walk-held-$season-${span%,*}.txt; done
done
wc -l $O/*.txt | tail -1
