"""The held-out sequences of decision 23-loop-round4, `loops --method both` (defaults unless
arguments are given), one line per sequence. B = the binary (default: this worktree's)."""
import json, os, subprocess, sys
HERE = os.path.dirname(os.path.abspath(__file__))
B = os.environ.get('B', os.path.join(HERE, '../../../target/release/l1place'))
sets = {
    'nordC-hog': [f'{HERE}/nord-c.txt', '--gt', 'aligned:2', '--descriptor', 'hog:64x48'],
    'nordC-ws-gist': [f'{HERE}/nord-c-ws.txt', '--gt', 'aligned:2', '--descriptor', 'gist'],
    'gplhalf-hog': [f'{HERE}/gpl-half.txt', '--gt', 'aligned:1', '--descriptor', 'hog:64x48'],
    'gplhalf-gist': [f'{HERE}/gpl-half.txt', '--gt', 'aligned:1', '--descriptor', 'gist'],
}
for seed in (9, 10, 11, 12):
    for density in (1, 2, 4):
        sets[f'syn-s{seed}-d{density}'] = ['synthetic', '--seed', str(seed), '--density', str(density)]
print(f"{'set':14} {'acc':>4} {'prec':>5} {'rec':>5} {'best@.9':>7} {'ratio':>5} {'AP':>5} {'nnAP':>5} {'R@1':>5} {'nnR1':>5} {'target':>6}")
for name, args in sets.items():
    out = f"{os.environ.get('OUT', '/tmp/r4/held')}_{name}"
    r = subprocess.run([B, 'loops', *args, '--method', 'both', '--out', out, '--json', *sys.argv[1:]],
                       capture_output=True, text=True)
    if r.returncode:
        print(name, r.stderr.strip()[:300])
        continue
    s = json.loads(r.stdout)
    l, n = s['methods']['l1'], s['methods']['nn']
    best = l['best_recall_at_precision_90']
    ratio = l['recall'] / best if best > 0 else 0
    met = l['precision'] >= 0.9 and l['recall'] >= 0.7 * best and l['average_precision'] >= n['average_precision'] \
        and l['recall_at_1'] >= n['recall_at_1']
    print(f"{name:14} {l['accepted']:4d} {l['precision']:5.3f} {l['recall']:5.3f} {best:7.3f} {ratio:5.2f} "
          f"{l['average_precision']:5.3f} {n['average_precision']:5.3f} {l['recall_at_1']:5.3f} "
          f"{n['recall_at_1']:5.3f} {'met' if met else 'missed':>6}", flush=True)
