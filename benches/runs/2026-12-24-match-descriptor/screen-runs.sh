#!/bin/sh
# Round 3 screen inputs: detections.csv of D0, D4, D5, D7 on gardens-point and Nordland's first
# 600 (run-nordland-600.sh writes the lists) at --sequence 1 and auto, into /tmp/r24md/screen/SET-K-NAME.
# usage: screen-runs.sh gardens|nordland
B=${L1PLACE_BIN:-target/release/l1place}
G=${GARDENS:-/work/shared/datasets/gardens-point}
S=/tmp/r24md/screen
for pair in D0=hog:64x48 D4=hog:64x48:shift1x0 D5=hog:64x48+hog:64x48:shift1x0 \
    D7=hog:64x48:patch5+hog:64x48:shift1x0:patch5; do
  name=${pair%%=*}; d=${pair#*=}
  for k in 1 auto; do
    case $1 in
      gardens) "$B" match --reference $G/reference --query $G/query --gt $G/gt_pairs.csv --method both \
        --sequence $k --descriptor "$d" --out $S/gardens-$k-$name > /dev/null 2>&1 ;;
      nordland) "$B" match --reference /tmp/nord-summer-600.txt --query /tmp/nord-winter-600.txt \
        --gt aligned:2 --method both --sequence $k --descriptor "$d" --out $S/nordland-$k-$name > /dev/null 2>&1 ;;
    esac
  done
done
