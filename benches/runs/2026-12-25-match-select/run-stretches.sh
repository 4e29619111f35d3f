#!/bin/sh
# After adoption (decision 24-match-select-default): Nordland cut into six stretches of 596
# frames (summer reference, winter query, aligned:2), single image, the default with the
# margin test and with the route test, and --fuse none; which evidence each test trusts.
B=${L1PLACE_BIN:-target/release/l1place}
N=${N:-/work/shared/datasets/nordland}
T=${TMPDIR:-/tmp}/select-stretch; mkdir -p "$T"
for s in 0 1 2 3 4 5; do
  for season in summer winter; do
    ls $N/$season | sort -V | sed -n "$((s*596+1)),$((s*596+596))p" | sed "s|^|$N/$season/|" > $T/$season-$s.txt
  done
  for t in margin route; do
    echo "== stretch $s test $t"
    $B match --reference $T/summer-$s.txt --query $T/winter-$s.txt --gt aligned:2 --sequence 1 \
      --fuse-test $t --out $T/o 2>&1 | grep -E "recall@1|fused" | sed 's/.*| //'
  done
  echo "== stretch $s none"
  $B match --reference $T/summer-$s.txt --query $T/winter-$s.txt --gt aligned:2 --sequence 1 \
    --fuse none --out $T/o 2>&1 | grep -E "recall@1" | sed 's/.*| //'
done
