#!/bin/sh
# Decision 24-match-sequence-length: full Nordland (summer reference, winter query, aligned:2),
# --method both --fuse none at --sequence K, one folder per K under /tmp/mseq-K.
# Usage: run-nordland.sh K...
B=${L1PLACE_BIN:-target/release/l1place}
N=${N:-/work/shared/datasets/nordland}
for k in "$@"; do
  /usr/bin/time -f "K=$k wall %e s" $B match --reference $N/summer --query $N/winter \
    --gt aligned:2 --method both --sequence $k --fuse none --out /tmp/mseq-$k 2>&1 | grep -v "outputs in"
done
