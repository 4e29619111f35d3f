#!/bin/sh
# K and pace of --sequence auto on every set read so far (whole-frame route test, nn only: fast).
B=${B:-/work/main/target/release/l1place}
N=/work/shared/datasets/nordland; G=/work/shared/datasets/gardens-point; C=/tmp/select-corridor
one() { name=$1; shift
  $B match "$@" --method nn --fuse none --out /tmp/kcheck-out --json 2>/dev/null | python3 -c "
import json,sys; s=json.load(sys.stdin); p=s['parameters']; r=p.get('route') or {}
print('$name', 'K', p['sequence'], 'pace', r.get('pace'), 'route', r.get('route'))"
}
one nordland --reference $N/summer --query $N/winter --gt aligned:2
one nord-swapped --reference $N/winter --query $N/summer --gt aligned:2
one choose --reference $N/summer --query /tmp/nw-choose.txt --gt /tmp/nw-choose-gt.csv
for s in speed10 speed5 speed7 speed4 speed20 speed13 slow10 fresh5 fresh3 slow5 gp2x gphalf; do
  one $s --reference /tmp/$s-ref.txt --query /tmp/$s-query.txt --gt /tmp/$s-gt.csv
done
one gardens --reference $G/reference --query $G/query --gt $G/gt_pairs.csv
one gp-swap --reference $G/query --query $G/reference --gt /tmp/gp-swap/gt_pairs.csv
one gp-shuffled --reference $G/reference --query /tmp/gp-shuffled/query --gt /tmp/gp-shuffled/gt_pairs.csv
one corridor --reference $C/ref.txt --query $C/query.txt --gt $C/gt.csv
