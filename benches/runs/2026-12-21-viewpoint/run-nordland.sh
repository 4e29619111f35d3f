#!/bin/sh
# Nordland, first 600 frames of each season (summer reference, winter query), reported only.
set -e
B=${B:-target/release/l1place}
N=${N:-$(cd ../shared/datasets/nordland && pwd)}
for s in summer winter; do ls $N/$s | sort -V | head -600 | sed "s|^|$N/$s/|" > /tmp/nord-$s-600.txt; done
for k in 1 auto; do
  for a in "one whole" "crops:5x3@0.8 whole" "crops:5x3@0.8 centre"; do
    set -- $a
    $B match --reference /tmp/nord-summer-600.txt --query /tmp/nord-winter-600.txt --gt aligned:2 \
      --method both --sequence $k --atoms $1 --query-view $2 --evidence positive --json --out /tmp/vp-nord > /tmp/vp-nord.json
    python3 -c "
import json; s=json.load(open('/tmp/vp-nord.json'))
r=lambda m: s['methods'][m]['recall_at_1']
print('nordland-first-600', '$1', '$2', '$k', s['parameters'].get('sequence'), '%.3f %.3f' % (r('l1'), r('nn')), '%.2f %.2f' % (s['methods']['l1']['ms_per_frame'], s['methods']['nn']['ms_per_frame']))"
  done
done
