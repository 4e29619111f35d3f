#!/bin/sh
# Decision 24-match-sequence-length, round 2's choice sets at (K, S) in 20 30 40 x 1 1.25:
# Nordland's choose third (winter 1-1192 against the full summer) and the 1.11x stretch
# (winter 1-1200 less every 10th against summer 1-1200: make-speed.py 1 1200 10 speed10).
B=${L1PLACE_BIN:-target/release/l1place}
N=${N:-/work/shared/datasets/nordland}
ls $N/winter | sort -V | head -1192 | sed "s|^|$N/winter/|" > /tmp/nw-choose.txt
python3 -c "open('/tmp/nw-choose-gt.csv','w').writelines(f'{q},{r}\\n' for q in range(1192) for r in range(max(0,q-2),q+3))"
for k in ${KS:-20 30 40}; do for s in ${SS:-1 1.25}; do
  echo "== choose-third K=$k S=$s"
  $B match --reference $N/summer --query /tmp/nw-choose.txt --gt /tmp/nw-choose-gt.csv --method both \
    --sequence $k --max-slope $s --fuse none --out /tmp/mseq2 2>&1 | grep recall@1 | sed 's/ms\/frame.*|/|/'
  [ -n "$CHOOSE_ONLY" ] && continue
  echo "== speed-1.11 K=$k S=$s"
  $B match --reference /tmp/speed10-ref.txt --query /tmp/speed10-query.txt --gt /tmp/speed10-gt.csv \
    --method both --sequence $k --max-slope $s --fuse none --out /tmp/mseq2 2>&1 | grep recall@1 | sed 's/ms\/frame.*|/|/'
done; done
