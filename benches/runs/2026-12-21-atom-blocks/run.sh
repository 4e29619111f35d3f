#!/bin/sh
# The gardens-point grid of docs/decisions/24-match-atom-blocks.md; one summary per run.
set -e
B=${B:-target/release/l1place}
D=${D:-../shared/datasets/gardens-point}
OUT=$(dirname "$0")
for k in 1 auto; do
  for a in one crops:3x1@0.7 crops:5x1@0.7 crops:5x3@0.7 crops:5x3@0.6 crops:5x3@0.8 crops:5x3@0.7:whole crops:5x3@0.7:mirror; do
    for e in abs positive; do
      [ "$a" = one ] && [ "$e" = positive ] && continue
      $B match --reference $D/reference --query $D/query --gt $D/gt_pairs.csv --method both \
        --sequence $k --atoms $a --evidence $e --json --out /tmp/atoms-run > /tmp/atoms-run.json
      python3 -c "
import json,sys; s=json.load(open('/tmp/atoms-run.json'))
r=lambda m: s['methods'][m]['recall_at_1']
print('$k', '$a', '$e', s['parameters'].get('sequence'), '%.3f %.3f' % (r('l1'), r('nn')), '%.2f %.2f' % (s['methods']['l1']['ms_per_frame'], s['methods']['nn']['ms_per_frame']), s['methods']['l1'].get('bytes_per_place', ''))"
    done
  done
done
