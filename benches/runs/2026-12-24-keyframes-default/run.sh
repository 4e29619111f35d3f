#!/bin/sh
# The issue-25 keyframe targets at the plain defaults of `l1place keyframes` (selector: the
# content stride, L = 6; descriptor gist), only --descriptor changed for the corridor.
# Run from the repository root after `cargo build --release`; outputs under $OUT.
set -e
B=target/release/l1place
D=../shared/datasets
OUT=${OUT:-/tmp/kf-default}
for d in gist hog:64x48 thumb:8x6; do
  $B keyframes $D/rtabmap-corridor --descriptor $d --gt $D/rtabmap-corridor/ground_truth.bmp \
    --out $OUT/corridor-$(echo $d | tr : -)
done
$B keyframes synthetic --out $OUT/synthetic
$B keyframes $D/nordland/summer $D/nordland/winter --gt aligned:2 --out $OUT/nordland
# Nordland under the other two descriptors (reported, not a target): only --descriptor changed.
for d in hog:64x48 thumb:8x6; do
  $B keyframes $D/nordland/summer $D/nordland/winter --descriptor $d --gt aligned:2 \
    --out $OUT/nordland-$(echo $d | tr : -)
done
