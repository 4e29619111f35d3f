#!/bin/sh
# After adoption (decision 24-match-select-default): rtabmap-corridor as a match set, its
# second lap (frames 43-84) against its first (1-42), ground truth read from the loop matrix
# (query q matches the first-lap frames of row 42 + q), --method both at K = 1 and auto, with
# --fuse none and the default.
B=${L1PLACE_BIN:-target/release/l1place}
C=${CORRIDOR:-/work/shared/datasets/rtabmap-corridor}
T=${TMPDIR:-/tmp}/select-corridor; mkdir -p "$T"
ls $C/*.jpg | sort -V > $T/all.txt
head -42 $T/all.txt > $T/ref.txt; tail -42 $T/all.txt > $T/query.txt
python3 - "$C/ground_truth.bmp" "$T/gt.csv" <<'PY'
import sys
import numpy as np
from PIL import Image
im = np.array(Image.open(sys.argv[1]).convert("L"))
with open(sys.argv[2], "w") as f:
    for q in range(42):
        f.writelines(f"{q},{r}\n" for r in np.nonzero(im[42 + q] > 0)[0] if r < 42)
PY
for k in 1 auto; do for f in none auto; do
  echo "== K=$k fuse=$f"
  $B match --reference $T/ref.txt --query $T/query.txt --gt $T/gt.csv --method both \
    --sequence $k --fuse $f --out $T/o 2>&1 | grep -E "recall@1|fused|sequence auto" | sed 's/.*| //'
done; done
