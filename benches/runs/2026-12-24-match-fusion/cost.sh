#!/bin/sh
# Cost side by side on gardens-point, single image, --method both: one atom per place (today's
# default), --fuse select (route) and the best fused form (C7), twice back to back.
B=${L1PLACE_BIN:-target/release/l1place}
D=${GARDENS:-/work/shared/datasets/gardens-point}
O=benches/runs/2026-12-24-match-fusion/cost-side-by-side.txt
for round in 1 2; do
  for a in "" "--fuse select" "--fuse prior --fuse-weight 0.25 --fuse-norm top"; do
    { echo "== round $round: $a"; uptime
      /usr/bin/time -f "wall %e s" $B match --reference $D/reference --query $D/query \
        --gt $D/gt_pairs.csv --method both --sequence 1 $a --out /tmp/fuse-cost 2>&1 \
        | grep -v "outputs in"; } >> $O
  done
done
