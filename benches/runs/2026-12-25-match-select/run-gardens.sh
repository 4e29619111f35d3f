#!/bin/sh
# Decision 24-match-select-default: gardens-point ordered, shuffled (SET=shuffled) or with the
# roles swapped (SET=swap), today's default (T0) and the two candidates, each --method both at
# --sequence 1 and auto; one block per run appended to gardens-$SET.txt.
# The shuffled set: /tmp/gp-shuffled (make-sets.py); the swapped set: day_right as query.
B=${L1PLACE_BIN:-target/release/l1place}
G=${GARDENS:-/work/shared/datasets/gardens-point}
SET=${SET:-ordered}
case $SET in
  ordered) REF=$G/reference; QRY=$G/query; GT=$G/gt_pairs.csv ;;
  shuffled) REF=$G/reference; QRY=/tmp/gp-shuffled/query; GT=/tmp/gp-shuffled/gt_pairs.csv ;;
  swap) REF=$G/query; QRY=$G/reference; GT=/tmp/gp-swap/gt_pairs.csv ;;
esac
O=$(dirname "$0")/gardens-$SET.txt
run() { # name, args...
  name=$1; shift
  for k in 1 auto; do
    { echo "== $name K=$k $*"
      /usr/bin/time -f "wall %e s" $B match --reference $REF --query $QRY --gt $GT \
        --method both --sequence $k "$@" --out /tmp/select-gp 2>&1 | grep -v "outputs in"; } >> $O
  done
}
for c in ${CANDIDATES:-T0 S1 S2}; do
  case $c in
    T0) run T0 --fuse none ;;
    S1) run S1 --fuse select --fuse-test route ;;
    S2) run S2 --fuse select --fuse-test margin ;;
  esac
done
