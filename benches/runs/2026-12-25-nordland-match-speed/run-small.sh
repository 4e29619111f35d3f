#!/bin/sh
# gardens-point and Nordland's first 600 frames of each season through `match --method both`
# with BASE and NEW, then same_answers.py on each pair (-> same-answers-small.txt).
# Usage: sh run-small.sh BASE_BIN NEW_BIN OUT_DIR
BASE=$1; NEW=$2; OUT=$3; R=$(dirname "$0")
G=/work/shared/datasets/gardens-point; N=/work/shared/datasets/nordland
mkdir -p "$OUT"
for s in summer winter; do
  ls $N/$s | sort -V | head -600 | sed "s|^|$N/$s/|" > "$OUT/$s-600.txt"
done
for which in base new; do
  bin=$BASE; [ "$which" = new ] && bin=$NEW
  $bin match --reference $G/reference --query $G/query --gt $G/gt_pairs.csv --method both --out "$OUT/gp-$which"
  $bin match --reference "$OUT/summer-600.txt" --query "$OUT/winter-600.txt" --gt aligned:2 --method both --out "$OUT/n600-$which"
done
python3 "$R/same_answers.py" "$OUT/gp-base" "$OUT/gp-new"
python3 "$R/same_answers.py" "$OUT/n600-base" "$OUT/n600-new"
