"""AUC between right and wrong hypotheses among frames with a limit that the defaults refuse, for
per-frame evidence of the diag column: own limit, place share, code concentration 1 - v2/v1
(the frame's second-best coefficient place, > 3 columns from its best, against its best)."""
import csv
import simulate as S


def auc(pos, neg):
    if not pos or not neg:
        return float('nan')
    wins = sum((p > n) + 0.5 * (p == n) for p in pos for n in neg)
    return wins / (len(pos) * len(neg))


print(f"{'set':10} {'right':>5} {'wrong':>5} AUC(limit) AUC(share) AUC(code conc.)")
for s in S.SETS:
    rows = [r for r in csv.DictReader(open(f'{S.PREFIX}_{s}/detections.csv')) if r['method'] == 'l1']
    recs, _ = S.load(s)
    base = S.simulate(recs)
    feats = {True: [], False: []}
    for r, row, l in zip(recs, rows, base):
        if r['t'] is None or l >= S.TAU or r['h'] is None:
            continue
        g = row['diag'].split(';')
        v1, v2 = float(g[7]), float(g[8])
        feats[r['ok']].append((r['t'], r['share'], 1 - v2 / v1 if v1 > 0 else 0))
    T, F = feats[True], feats[False]
    print(f'{s:10} {len(T):5d} {len(F):5d} ' + ' '.join(f'{auc([t[k] for t in T], [f[k] for f in F]):10.3f}' for k in range(3)))
