#!/bin/sh
# The `--chain-bonus 0` records the replay reads (PREFIX_SET folders), with this worktree's binary.
set -e
B=${L1PLACE_BIN:-$(dirname "$0")/../../../target/release/l1place}
P=${PREFIX:-/tmp/cb0}
H=$(dirname "$0")/../2026-12-24-loop-chain-length/harness.py
L1PLACE_BIN=$B OUT=$P python3 "$H" --chain-bonus 0
$B loops synthetic --density 2 --seed 8 --descriptor thumb:8x6 --method both --out ${P}_s8 --json --chain-bonus 0 > /dev/null
# The property test's two runs (tests/loop_closure.rs, the_longer_line_only_adds_to_the_shorter).
$B loops synthetic --density 2 --descriptor thumb:8x6 --slack max --decision explained --long-sequence 0 --out ${P}_propK5 --json --chain-bonus 0 > /dev/null
$B loops synthetic --density 2 --descriptor thumb:8x6 --slack max --decision explained --out ${P}_propK5L10 --json --chain-bonus 0 > /dev/null
