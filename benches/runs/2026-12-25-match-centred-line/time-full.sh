#!/bin/sh
# Decision 24-match-centred-line, (d) repeated: the full Nordland (winter against summer) at the
# defaults, alternating the binaries ($TODAY, $CAND), PAIRS times each; wall and the engine's
# own solve time per frame (identical work in both: the same steps per frame).
TODAY=${TODAY:-/tmp/l1place-today}
CAND=${CAND:-target/release/l1place}
N=${N:-/work/shared/datasets/nordland}
for p in $(seq ${PAIRS:-2}); do
  for v in cand today; do
    [ $v = today ] && B=$TODAY || B=$CAND
    /usr/bin/time -f "pair $p $v wall %e s" $B match --reference $N/summer --query $N/winter \
      --gt aligned:2 --method both --out /tmp/time-$v 2>&1 | grep wall
    python3 -c "import json; m = json.load(open('/tmp/time-$v/summary.json'))['methods']['l1']; print('pair $p $v l1 solve ms/frame', round(m['solve_ms_per_frame'], 2), 'steps', round(m['steps_per_frame'], 3))"
  done
done
