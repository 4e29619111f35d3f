#!/bin/sh
# gardens-point through `l1place match` (this branch), R@1 l1 / nn per line.
B=/work/wt-view/target/release/l1place; D=/work/shared/datasets/gardens-point
run() { out=$(mktemp -d /tmp/vp/run.XXXX); $B match --reference $D/reference --query $D/query --gt $D/gt_pairs.csv --method both --json --out $out "$@" 2>/dev/null | python3 -c "import json,sys; s=json.load(sys.stdin); print('$*', '|', s['parameters'].get('sequence'), '| l1 %.3f nn %.3f | ms l1 %.1f nn %.1f' % (s['l1']['recall_at_1'], s['nn']['recall_at_1'], s['l1']['ms_per_frame'], s['nn']['ms_per_frame']))"; }
for args in "$@"; do eval run $args; done
