#!/bin/sh
# Gardens-point, the rule's candidates C1-C12 (decision 24-match-fusion) and today's default,
# each --method both at --sequence 1 and auto; one line block per run into gardens-point.txt.
B=${L1PLACE_BIN:-target/release/l1place}
D=${GARDENS:-/work/shared/datasets/gardens-point}
O=benches/runs/2026-12-24-match-fusion/gardens-point.txt
run() { # name, args...
  name=$1; shift
  for k in 1 auto; do
    { echo "== $name K=$k $*"
      /usr/bin/time -f "wall %e s" $B match --reference $D/reference --query $D/query --gt $D/gt_pairs.csv \
        --method both --sequence $k "$@" --out /tmp/fuse-gp 2>&1 | grep -v "outputs in"; } >> $O
  done
}
run C0-today
run C1 --fuse sum --fuse-norm z
run C2 --fuse sum --fuse-norm top
run C3 --fuse select --fuse-test route
run C4 --fuse select --fuse-test margin
n=5
for g in 0.25 0.5; do for norm in z top; do for t in route margin; do
  run C$n --fuse prior --fuse-weight $g --fuse-norm $norm --fuse-test $t
  n=$((n+1))
done; done; done
