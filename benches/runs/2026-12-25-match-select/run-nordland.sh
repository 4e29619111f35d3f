#!/bin/sh
# Decision 24-match-select-default: Nordland (summer reference, winter query; SWAP=1 the
# seasons swapped) over the first 600 frames (FIRST=600) or all, --method both at --sequence 1
# and auto, for the candidates named (T0 today's default, S1 route, S2 margin); one block per
# run appended to nordland-$TAG.txt.
B=${L1PLACE_BIN:-target/release/l1place}
N=${N:-/work/shared/datasets/nordland}
REF=summer; QRY=winter; [ "${SWAP:-0}" = 1 ] && { REF=winter; QRY=summer; }
TAG=${FIRST:-full}$([ "${SWAP:-0}" = 1 ] && echo -swap)
for s in summer winter; do
  ls $N/$s | sort -V | head -${FIRST:-100000} | sed "s|^|$N/$s/|" > /tmp/select-nord-$s.txt
done
O=$(dirname "$0")/nordland-$TAG.txt
run() { # name, args...
  name=$1; shift
  for k in 1 auto; do
    { echo "== $name K=$k $*"
      /usr/bin/time -f "wall %e s" $B match --reference /tmp/select-nord-$REF.txt \
        --query /tmp/select-nord-$QRY.txt --gt aligned:2 --method both --sequence $k "$@" \
        --out /tmp/select-nord 2>&1 | grep -v "outputs in"; } >> $O
  done
}
for c in ${CANDIDATES:-T0 S2}; do
  case $c in
    T0) run T0 --fuse none ;;
    S1) run S1 --fuse select --fuse-test route ;;
    S2) run S2 --fuse select --fuse-test margin ;;
  esac
done
