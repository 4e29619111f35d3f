"""Why are right hypotheses refused? Reads the diagnostic study build's records (diag-column.patch):
PREFIX0_SET (--chain-bonus 0) and PREFIXD_SET (defaults, unpatched binary is fine).

  python3 diagnose.py [PREFIX0 [PREFIXD]]
"""
import csv, sys, statistics as st
P0 = sys.argv[1] if len(sys.argv) > 1 else '/tmp/r4/x0'
PD = sys.argv[2] if len(sys.argv) > 2 else '/tmp/r4/d'
TAU = 0.6
SETS = ['corr-hog', 'corr-gist', 'corr-thumb', 'gpl-hog', 'gpl-gist', 'syn1', 'syn2', 'syn4', 's8']


def rows(prefix, name, method='l1'):
    return [r for r in csv.DictReader(open(f'{prefix}_{name}/detections.csv')) if r['method'] == method]


def load(name):
    x0, d, nn = rows(P0, name), rows(PD, name), {int(r['frame']): r for r in rows(P0, name, 'nn')}
    out = []
    for a, b in zip(x0, d):
        if not a['hypothesis']:
            continue
        g = a['diag'].split(';')
        h = int(a['hypothesis'])
        t0 = float(a['tau_limit']) if a['tau_limit'] else None
        td = float(b['tau_limit']) if b['tau_limit'] else None
        n = nn.get(int(a['frame']))
        hn = int(n['hypothesis']) if n and n['hypothesis'] else None
        cb = int(g[5]) if g[5] else None
        out.append(dict(frame=int(a['frame']), h=h, ok=a['correct'] == 'true', acc=b['accepted'] == 'true',
                        t0=t0, td=td, gate=g[0], share=float(g[1]), nn=hn,
                        nn_agree=hn is not None and abs(hn - h) <= 3,
                        code_agree=cb is not None and abs(cb - h) <= 3,
                        score=float(a['score']), rival=float(g[4]) if g[4] else 0.0))
    return out


def why(r):
    if r['acc']:
        return 'accepted'
    if r['t0'] is None:
        return 'gate:' + r['gate']
    if r['td'] > r['t0']:
        return 'lifted<tau'
    return 'limit<tau'


def q(v):
    if not v:
        return '-'
    v = sorted(v)
    return '/'.join(f'{v[int(p * (len(v) - 1))]:.2f}' for p in (0.25, 0.5, 0.75))


print('Right hypotheses (correct) and wrong ones, by what refused them at the defaults')
for s in SETS:
    recs = load(s)
    for ok in (True, False):
        sub = [r for r in recs if r['ok'] == ok]
        c = {}
        for r in sub:
            c[why(r)] = c.get(why(r), 0) + 1
        print(f"{s:10} {'right' if ok else 'wrong'} n={len(sub):4d} " + ' '.join(f'{k}={v}' for k, v in sorted(c.items())))
print()
print('Among frames refused but with a limit (limit<tau or lifted<tau): quartiles of own limit,')
print('place share, share agreeing with nn (+-3), share agreeing with code argmax (+-3)')
for s in SETS:
    recs = load(s)
    for ok in (True, False):
        sub = [r for r in recs if r['ok'] == ok and not r['acc'] and r['t0'] is not None]
        if not sub:
            continue
        nna = sum(r['nn_agree'] for r in sub) / len(sub)
        ca = sum(r['code_agree'] for r in sub) / len(sub)
        print(f"{s:10} {'right' if ok else 'wrong'} n={len(sub):4d} limit {q([r['t0'] for r in sub])} "
              f"share {q([r['share'] for r in sub])} nn-agree {nna:.2f} code-agree {ca:.2f}")
print()
print('Accepted at defaults: same statistics')
for s in SETS:
    recs = load(s)
    for ok in (True, False):
        sub = [r for r in recs if r['ok'] == ok and r['acc']]
        if not sub:
            continue
        nna = sum(r['nn_agree'] for r in sub) / len(sub)
        ca = sum(r['code_agree'] for r in sub) / len(sub)
        print(f"{s:10} {'right' if ok else 'wrong'} n={len(sub):4d} limit {q([r['t0'] for r in sub])} "
              f"share {q([r['share'] for r in sub])} nn-agree {nna:.2f} code-agree {ca:.2f}")
