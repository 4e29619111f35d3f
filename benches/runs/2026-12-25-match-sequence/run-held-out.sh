#!/bin/sh
# Decision 24-match-sequence-length, held out: gardens-point, gardens-point swapped and
# rtabmap-corridor lap 2 against lap 1 at match's defaults with --sequence K (on a route the
# route test picks K), --method both. The swapped set's pairs: ../2026-12-25-match-select/make-sets.py;
# the corridor's lists and pairs: ../2026-12-25-match-select/run-corridor-laps.sh (in /tmp/select-corridor).
# Usage: run-held-out.sh K...
B=${L1PLACE_BIN:-target/release/l1place}
G=${GARDENS:-/work/shared/datasets/gardens-point}
C=/tmp/select-corridor
for k in "$@"; do
  for set in gardens swap corridor; do
    case $set in
      gardens) R=$G/reference; Q=$G/query; T=$G/gt_pairs.csv ;;
      swap) R=$G/query; Q=$G/reference; T=/tmp/gp-swap/gt_pairs.csv ;;
      corridor) R=$C/ref.txt; Q=$C/query.txt; T=$C/gt.csv ;;
    esac
    echo "== $set K=$k"
    $B match --reference $R --query $Q --gt $T --method both --sequence $k --out /tmp/mseq-held 2>&1 \
      | grep -E "recall@1" | sed 's/ms\/frame.*|/|/'
  done
done
