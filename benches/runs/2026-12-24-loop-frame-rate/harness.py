"""Decision 23-loop-frame-rate: `loops --method both` on the choice sets (or, with HELD=1, the
held-out ones; HELD=fresh, decision 23-loop-null-warmup's fresh held-out), one line per set with the five conditions, then the count of conditions met.
B = the binary (default: this worktree's); extra arguments go to every run; SETS=a,b limits
the sets; DENSE / ZOOM = the folders make.py / make_zoom.py wrote (default /tmp/fr/dense, zoom)."""
import csv, json, os, subprocess, sys
HERE = os.path.dirname(os.path.abspath(__file__))
B = os.environ.get('B', os.path.join(HERE, '../../../target/release/l1place'))
D = os.environ.get('L1PLACE_DATA', '/work/shared/datasets')
R4 = os.path.join(HERE, '../2026-12-24-loop-round4')
DENSE, ZOOM = os.environ.get('DENSE', '/tmp/fr/dense'), os.environ.get('ZOOM', '/tmp/fr/zoom')
corr = [f'{D}/rtabmap-corridor', '--gt', f'{D}/rtabmap-corridor/ground_truth.bmp']
gpl = [f'{D}/gardens-point-loop/frames', '--gt', f'{D}/gardens-point-loop/gt_pairs.csv']
choice = {
    'corr-hog': corr + ['--descriptor', 'hog:64x48'], 'corr-gist': corr + ['--descriptor', 'gist'],
    'corr-thumb': corr + ['--descriptor', 'thumb:8x6'],
    'gpl-hog': gpl + ['--descriptor', 'hog:64x48'], 'gpl-gist': gpl + ['--descriptor', 'gist'],
}
held = {
    'nordC-hog': [f'{R4}/nord-c.txt', '--gt', 'aligned:2', '--descriptor', 'hog:64x48'],
    'nordC-ws-gist': [f'{R4}/nord-c-ws.txt', '--gt', 'aligned:2', '--descriptor', 'gist'],
    'gplhalf-hog': [f'{R4}/gpl-half.txt', '--gt', 'aligned:1', '--descriptor', 'hog:64x48'],
    'gplhalf-gist': [f'{R4}/gpl-half.txt', '--gt', 'aligned:1', '--descriptor', 'gist'],
}
for seed in ('default', 1, 2, 3):
    for d in (1, 2, 4):
        choice[f'syn-s{seed}-d{d}'] = ['synthetic', '--density', str(d)] + ([] if seed == 'default' else ['--seed', str(seed)])
for seed in (9, 10, 11, 12):
    for d in (1, 2, 4):
        held[f'syn-s{seed}-d{d}'] = ['synthetic', '--seed', str(seed), '--density', str(d)]
for desc in ('hog:64x48', 'gist', 'thumb:8x6'):
    short = desc.split(':')[0]
    choice[f'dense-{short}'] = [f'{DENSE}/list.txt', '--gt', f'{DENSE}/gt.csv', '--descriptor', desc]
    held[f'zoom-{short}'] = [f'{ZOOM}/list.txt', '--gt', f'{ZOOM}/gt.csv', '--descriptor', desc]
W = os.path.join(HERE, '../2026-12-25-loop-null-warmup')
fresh = {}
for part in ('d', 'd-ws', 'e', 'e-ws'):
    for desc in ('hog:64x48', 'gist'):
        fresh[f"nord{part}-{desc.split(':')[0]}"] = [f'{W}/nord-{part}.txt', '--gt', 'aligned:2', '--descriptor', desc]
for seed in range(13, 19):
    for d in (1, 2, 4):
        fresh[f'syn-s{seed}-d{d}'] = ['synthetic', '--seed', str(seed), '--density', str(d)]
sets = {'1': held, 'fresh': fresh}.get(os.environ.get('HELD'), choice)
only = os.environ.get('SETS')
tag = os.environ.get('TAG', 'run')
print(f"{'set':14} {'acc':>4} {'prec':>5} {'rec':>5} {'best':>5} {'ratio':>5} {'AP':>5} {'nnAP':>5} "
      f"{'R@1':>5} {'nnR1':>5} {'inRP':>4} {'step':>9} {'K':>7} {'RP':>7} met", flush=True)
total = 0
for name, args in sets.items():
    if only and name not in only.split(','):
        continue
    out = f'/tmp/fr/{tag}_{name}'
    r = subprocess.run([B, 'loops', *args, '--method', 'both', '--out', out, '--json', *sys.argv[1:]],
                       capture_output=True, text=True)
    if r.returncode:
        print(name, r.stderr.strip()[:300], flush=True)
        continue
    s = json.loads(r.stdout)
    l, n = s['methods']['l1'], s['methods']['nn']
    best = l['best_recall_at_precision_90']
    ratio = l['recall'] / best if best > 0 else 0
    rows = [x for x in csv.DictReader(open(f'{out}/detections.csv')) if x['method'] == 'l1']
    inrp = sum(x['accepted'] == 'true' and x['hypothesis'] != '' and x['recent_past'] != ''
               and int(x['frame']) - int(x['hypothesis']) <= int(x['recent_past']) for x in rows)
    rng = lambda key: (lambda v: f"{min(v):g}-{max(v):g}" if v else '-')(
        [float(x[key]) for x in rows if x.get(key, '') not in ('', None)])
    conds = [l['precision'] >= 0.9, best == 0 or l['recall'] >= 0.7 * best,
             l['average_precision'] >= n['average_precision'], l['recall_at_1'] >= n['recall_at_1'], inrp == 0]
    total += sum(conds)
    print(f"{name:14} {l['accepted']:4d} {l['precision']:5.3f} {l['recall']:5.3f} {best:5.3f} {ratio:5.2f} "
          f"{l['average_precision']:5.3f} {n['average_precision']:5.3f} {l['recall_at_1']:5.3f} "
          f"{n['recall_at_1']:5.3f} {inrp:4d} {rng('camera_step'):>9} {rng('sequence'):>7} "
          f"{rng('recent_past'):>7} {''.join('PRAN0'[i] if c else '.' for i, c in enumerate(conds))}", flush=True)
print(f"conditions met: {total}")
