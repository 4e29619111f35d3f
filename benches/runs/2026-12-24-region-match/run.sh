#!/bin/sh
# usage: run.sh NAME ARGS... — one `l1place match` run on gardens-point, summary lines appended to gardens-point.txt
G=${GARDENS:-/work/shared/datasets/gardens-point}
B=${L1PLACE_BIN:-target/release/l1place}
name=$1; shift
out=/tmp/r24/$name
{ echo "== $name: $*"; "$B" match --reference $G/reference --query $G/query --gt $G/gt_pairs.csv --method both --out "$out" "$@" 2>&1 | grep -v "outputs in"; } >> benches/runs/2026-12-24-region-match/gardens-point.txt
