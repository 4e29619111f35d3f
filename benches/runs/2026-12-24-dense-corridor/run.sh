#!/bin/bash
# usage: run.sh NAME DESCRIPTOR [extra loops args] — `loops --method both` on the dense corridor
# made by make.py in $OUT (default /tmp/dense); one line of numbers per run.
B=${B:-/work/main/target/release/l1place}
OUT=${OUT:-/tmp/dense}
name=$1; d=$2; shift 2
$B loops "$OUT/list.txt" --gt "$OUT/gt.csv" --descriptor "$d" --method both --out "$OUT/o-$name" --json "$@" \
  > "$OUT/o-$name.json" 2> "$OUT/o-$name.err" || { tail -1 "$OUT/o-$name.err"; exit 1; }
python3 - "$OUT/o-$name" "$name" <<'PY'
import json, sys, csv
out, n = sys.argv[1], sys.argv[2]
s = json.load(open(f'{out}.json')); l = s['methods']['l1']; m = s['methods']['nn']
b = l['best_recall_at_precision_90']
rows = [r for r in csv.DictReader(open(f'{out}/detections.csv')) if r['method'] == 'l1']
fp = sum(r['accepted'] == 'true' and r['correct'] == 'false' for r in rows)
windows = sorted({int(r['recent_past']) for r in rows})
print(f"{n:12} acc {l['accepted']:3d} P {l['precision']:.3f} R {l['recall']:.3f} best {b:.3f} "
      f"ratio {l['recall']/b if b else 0:.2f} AP {l['average_precision']:.3f}/{m['average_precision']:.3f} "
      f"R1 {l['recall_at_1']:.3f}/{m['recall_at_1']:.3f} FP {fp} recent past {windows[0]}-{windows[-1]}")
PY
