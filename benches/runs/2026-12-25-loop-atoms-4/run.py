"""Decision 23-loop-atoms round 4: today (one atom) and A-max on the fresh Nordland stretches.
B = the study build with `--block-evidence` (candidate-block-evidence.patch); LISTS = make_lists.sh's folder."""
import json, os, subprocess
B = os.environ.get('B', '/work/wt-amax/target/release/l1place')
L = os.environ.get('LISTS', '/tmp/r4')
AMAX = ['--atoms', 'crops:3x1@0.8:whole', '--block-evidence', 'max']
loops = {'nord-e': 'hog:64x48', 'nord-e-ws': 'gist', 'nord-f': 'hog:64x48', 'nord-f-ws': 'gist'}
walks = [f'{s}-{p}' for s in ('summer', 'winter') for p in ('e', 'f')]

def run(name, desc, extra, tag, gt):
    out = f'{L}/out-{tag}-{name}-{desc.split(":")[0]}'
    args = [B, 'loops', f'{L}/{name}.txt', '--descriptor', desc, '--method', 'both', '--out', out, '--json', *extra]
    r = subprocess.run(args + (['--gt', 'aligned:2'] if gt else []), capture_output=True, text=True)
    if r.returncode:
        raise SystemExit(f'{name}: {r.stderr.strip()[:300]}')
    return json.loads(r.stdout)['methods']

print(f"{'loop run':16} {'who':5} {'acc':>4} {'prec':>5} {'rec':>5} {'AP':>5} {'nnAP':>5} {'R@1':>5} {'nnR1':>5} PAN", flush=True)
for name, desc in loops.items():
    for tag, extra in (('one', []), ('amax', AMAX)):
        m = run(name, desc, extra, tag, True)
        l, n = m['l1'], m['nn']
        c = [l['precision'] >= 0.9, l['average_precision'] >= n['average_precision'], l['recall_at_1'] >= n['recall_at_1']]
        print(f"{name:16} {tag:5} {l['accepted']:4d} {l['precision']:5.3f} {l['recall']:5.3f} {l['average_precision']:5.3f} "
              f"{n['average_precision']:5.3f} {l['recall_at_1']:5.3f} {n['recall_at_1']:5.3f} "
              f"{''.join('PAN'[i] if ok else '.' for i, ok in enumerate(c))}", flush=True)
print(f"\n{'walk (no revisit)':24} false loops accepted: one / A-max", flush=True)
for name in walks:
    for desc in ('hog:64x48', 'gist'):
        a = [run(name, desc, extra, tag, False)['l1']['accepted'] for tag, extra in (('one', []), ('amax', AMAX))]
        print(f"{name + ' ' + desc:24} {a[0]:4d} / {a[1]:4d}", flush=True)
