#!/bin/sh
# Round 3 of docs/decisions/24-match-atom-blocks.md on gardens-point: the query's view.
set -e
B=${B:-target/release/l1place}
D=${D:-../shared/datasets/gardens-point}
for k in 1 auto; do
  for v in whole centre; do
    for a in crops:5x3@0.8 crops:7x3@0.8 crops:7x3@0.75 crops:9x3@0.8 crops:5x1@0.8; do
      $B match --reference $D/reference --query $D/query --gt $D/gt_pairs.csv --method both \
        --sequence $k --atoms $a --query-view $v --evidence positive --json --out /tmp/vp-run3 > /tmp/vp-run3.json
      python3 -c "
import json; s=json.load(open('/tmp/vp-run3.json'))
r=lambda m: s['methods'][m]['recall_at_1']
print('$k', '$v', '$a', s['parameters'].get('sequence'), '%.3f %.3f' % (r('l1'), r('nn')), '%.2f %.2f' % (s['methods']['l1']['ms_per_frame'], s['methods']['nn']['ms_per_frame']))"
    done
  done
done
