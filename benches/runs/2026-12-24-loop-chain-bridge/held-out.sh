#!/bin/sh
# Held out, run once after the choice: the five unseen sequences (the main owner's run.py),
# then Nordland 600 + 600 and the synthetic world at density 8, with this worktree's binary.
B=${B:-$(cd "$(dirname "$0")/../../.." && pwd)/target/release/l1place}
U=$(dirname "$0")/../2026-12-24-unseen-sequences
D=/work/shared/datasets
B=$B python3 "$U/run.py"
(ls $D/nordland/summer/* | sort | head -600; ls $D/nordland/winter/* | sort | head -600) > /tmp/nord600.txt
for s in nord syn8; do
  case $s in
    nord) args="/tmp/nord600.txt --gt aligned:2 --descriptor hog:64x48" ;;
    syn8) args="synthetic --density 8" ;;
  esac
  $B loops $args --method both --out /tmp/cbh_$s --json | python3 -c "
import json, sys
s = json.load(sys.stdin)['methods']; l, n = s['l1'], s['nn']
b = l['best_recall_at_precision_90']
print(f\"$s accepted {l['accepted']} P {l['precision']:.3f} R {l['recall']:.3f} best {b:.3f} ratio {l['recall'] / b:.2f} AP {l['average_precision']:.3f} (nn {n['average_precision']:.3f}) R@1 {l['recall_at_1']:.3f} (nn {n['recall_at_1']:.3f})\")"
done
