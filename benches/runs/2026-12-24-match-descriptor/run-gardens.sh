#!/bin/sh
# Grid of decision 24-match-descriptor on gardens-point (chooses): each descriptor at
# --sequence 1 and auto, --method both, every other match default; lines appended to gardens-point.txt.
G=${GARDENS:-/work/shared/datasets/gardens-point}
B=${L1PLACE_BIN:-target/release/l1place}
O=benches/runs/2026-12-24-match-descriptor/gardens-point.txt
for d in "$@"; do
  for k in 1 auto; do
    { echo "== gardens-point K=$k --descriptor $d"
      "$B" match --reference $G/reference --query $G/query --gt $G/gt_pairs.csv --method both \
        --sequence $k --descriptor "$d" --out /tmp/r24md/gp 2>&1 | grep -v "outputs in"; } >> $O
  done
done
