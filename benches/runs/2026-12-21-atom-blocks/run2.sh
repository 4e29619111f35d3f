#!/bin/sh
# Round 2 of docs/decisions/24-match-atom-blocks.md on gardens-point.
set -e
B=${B:-target/release/l1place}
D=${D:-../shared/datasets/gardens-point}
for k in 1 auto; do
  for d in hog:64x48 hog:64x48:shift1 hog:64x48:shift2; do
    for a in one crops:5x3@0.8 crops:5x3@0.9 crops:3x3@0.8; do
      $B match --reference $D/reference --query $D/query --gt $D/gt_pairs.csv --method both \
        --sequence $k --descriptor $d --atoms $a --evidence positive --json --out /tmp/atoms-run2 > /tmp/atoms-run2.json
      python3 -c "
import json; s=json.load(open('/tmp/atoms-run2.json'))
r=lambda m: s['methods'][m]['recall_at_1']
print('$k', '$d', '$a', s['parameters'].get('sequence'), '%.3f %.3f' % (r('l1'), r('nn')), '%.2f %.2f' % (s['methods']['l1']['ms_per_frame'], s['methods']['nn']['ms_per_frame']))"
    done
  done
done
