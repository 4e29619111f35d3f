#!/bin/sh
# The same nine sets (and the property test's two runs) at the defaults: what the replay of
# today's cell must reproduce record for record.
set -e
B=${L1PLACE_BIN:-$(dirname "$0")/../../../target/release/l1place}
P=${PREFIX:-/tmp/cbd}
H=$(dirname "$0")/../2026-12-24-loop-chain-length/harness.py
L1PLACE_BIN=$B OUT=$P python3 "$H" "$@"
$B loops synthetic --density 2 --seed 8 --descriptor thumb:8x6 --method both --out ${P}_s8 --json "$@" > /dev/null
$B loops synthetic --density 2 --descriptor thumb:8x6 --slack max --decision explained --long-sequence 0 --out ${P}_propK5 --json "$@" > /dev/null
$B loops synthetic --density 2 --descriptor thumb:8x6 --slack max --decision explained --out ${P}_propK5L10 --json "$@" > /dev/null
