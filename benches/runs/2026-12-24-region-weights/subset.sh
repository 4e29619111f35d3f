#!/bin/sh
# Builds /tmp/gp2: gardens-point's reference, every 2nd query (0, 2, 4, …) renumbered 0..99, and
# gt_pairs.csv restricted to those queries and renumbered alike (the screen of round 4).
G=${GARDENS:-/work/shared/datasets/gardens-point}
mkdir -p /tmp/gp2/query
for f in $(ls "$G/query" | sort); do
  n=$((10#${f%.png}))
  [ $((n % 2)) -eq 0 ] && ln -sf "$G/query/$f" "/tmp/gp2/query/$(printf %04d $((n / 2))).png"
done
awk -F, '$1 % 2 == 0 { print $1 / 2 "," $2 }' "$G/gt_pairs.csv" > /tmp/gp2/gt_pairs.csv
ln -sfn "$G/reference" /tmp/gp2/reference
