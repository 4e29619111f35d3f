#!/bin/sh
# Cost side by side on gardens-point, single image, twice back to back: one atom per place
# (the default pipeline, and the same atom through the block pipeline) and --regions (the pick).
G=${GARDENS:-/work/shared/datasets/gardens-point}
B=${L1PLACE_BIN:-target/release/l1place}
O=benches/runs/2026-12-24-region-match/cost-side-by-side.txt
uptime >> $O
for round in 1 2; do
  for a in "" "--atoms crops:1x1@1" "--descriptor hog:160x88 --regions 7x1 --region-atoms regions --region-candidates 10 --evidence positive"; do
    $B match --reference $G/reference --query $G/query --gt $G/gt_pairs.csv --method both --sequence 1 \
      $a --json --out /tmp/r24/cost > /tmp/r24/cost.json
    python3 -c "
import json; s=json.load(open('/tmp/r24/cost.json')); m=s['methods']
b=m['l1'].get('bytes_per_place', 1260*8)
print('round $round', repr('$a' or 'default (one atom)'), 'describe_s %.2f' % s['describe_seconds'],
      ' '.join('%s R@1 %.3f ms/query %.2f' % (k, m[k]['recall_at_1'], m[k]['ms_per_frame']) for k in ('l1','nn')), 'bytes/place %d' % b)" >> $O
  done
done
uptime >> $O
