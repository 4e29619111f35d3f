#!/bin/sh
# Full Nordland (summer reference, winter query, 3,576 each) at `match`'s defaults, before
# (BASE: main at 0d5b1dc) and after (NEW: this branch), alternated in one session, each run's
# wall / user / sys time and the machine load beside it; the answers compared run by run.
# Usage: sh run-alternating.sh BASE_BIN NEW_BIN OUT_DIR [ROUNDS] [extra match flags...]
BASE=$1; NEW=$2; OUT=$3; ROUNDS=${4:-3}; shift 4 2>/dev/null
N=/work/shared/datasets/nordland; R=$(dirname "$0")
mkdir -p "$OUT"
for i in $(seq 1 "$ROUNDS"); do
  for which in base new; do
    bin=$BASE; [ "$which" = new ] && bin=$NEW
    run="$OUT/$which-$i"
    before=$(uptime | sed 's/.*load average: //')
    /usr/bin/time -f "%e %U %S" -o "$run.time" "$bin" match --reference $N/summer --query $N/winter \
      --gt aligned:2 "$@" --out "$run" > "$run.txt" 2>&1
    after=$(uptime | sed 's/.*load average: //')
    echo "$which round $i: wall/user/sys $(cat "$run.time") s; load before $before, after $after; $(grep -o 'described in [0-9.]* s' "$run.txt"); $(grep -o '[0-9.]* ms/frame' "$run.txt" | tr '\n' ' ')"
  done
  python3 "$R/same_answers.py" "$OUT/base-$i" "$OUT/new-$i"
done
