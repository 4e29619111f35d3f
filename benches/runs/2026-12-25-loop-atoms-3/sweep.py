"""Round 3 of decision 23-loop-atoms: the five conditions of harness.py at any τ, read off a run's
detections.csv (accepted at τ exactly when tau_limit ≥ τ) and summary.json (AP, R@1, best recall
at P ≥ 0.9 do not read τ). Usage: sweep.py PREFIX_FOR_IMAGES PREFIX_FOR_SYNTHETIC TAU..."""
import csv, json, sys, os

def conditions(run, tau):
    s = json.load(open(f'{run}/summary.json'))
    l, n = s['methods']['l1'], s['methods']['nn']
    rows = [x for x in csv.DictReader(open(f'{run}/detections.csv')) if x['method'] == 'l1']
    acc = [x for x in rows if x['tau_limit'] != '' and float(x['tau_limit']) >= tau]
    correct = sum(x['correct'] == 'true' for x in acc)
    prec = correct / len(acc) if acc else 1.0
    rec = correct / l['frames_with_loop'] if l['frames_with_loop'] else 0.0
    best = l['best_recall_at_precision_90']
    inrp = sum(x['hypothesis'] != '' and x['recent_past'] != ''
               and int(x['frame']) - int(x['hypothesis']) <= int(x['recent_past']) for x in acc)
    conds = [prec >= 0.9, best == 0 or rec >= 0.7 * best,
             l['average_precision'] >= n['average_precision'], l['recall_at_1'] >= n['recall_at_1'], inrp == 0]
    return dict(acc=len(acc), prec=prec, rec=rec, best=best, conds=conds)

def flags(c):
    return ''.join('PRAN0'[i] if ok else '.' for i, ok in enumerate(c['conds']))

IMAGES = ['corr-hog', 'corr-gist', 'corr-thumb', 'gpl-hog', 'gpl-gist', 'dense-hog', 'dense-gist', 'dense-thumb']
SYN = [f'syn-s{s}-d{d}' for s in ('default', 1, 2, 3) for d in (1, 2, 4)]
CONFIGS = [('A-max', 'a2max'), ('A-l2', 'a2l2'), ('A-sum', 'la-A'), ('B-max', 'b2max'), ('B-sum', 'la-B'), ('C-sum', 'la-C')]
GRID = [round(0.30 + 0.01 * i, 2) for i in range(61)]

def table(runs, tau_of):
    """{set: conditions} for runs {set: folder}, each at tau_of(set)."""
    return {name: conditions(folder, tau_of(name)) for name, folder in runs.items()}

def score(base, cand):
    """(count, lost): the candidate's count and the conditions met in base that it loses."""
    count = sum(sum(c['conds']) for c in cand.values())
    lost = [f'{n}:{"PRAN0"[i]}' for n in base for i in range(5) if base[n]['conds'][i] and not cand[n]['conds'][i]]
    return count, lost

def plateau(points, best):
    """The centre of the widest contiguous run of grid points at `best`, ties nearer 0.6."""
    runs, cur = [], []
    for tau, ok in points:
        if ok:
            cur.append(tau)
        elif cur:
            runs.append(cur); cur = []
    if cur:
        runs.append(cur)
    width = max(len(r) for r in runs)
    wide = [r for r in runs if len(r) == width]
    centre = lambda r: r[len(r) // 2] if len(r) % 2 else min(r[len(r) // 2 - 1:len(r) // 2 + 1], key=lambda t: abs(t - 0.6))
    return min((centre(r) for r in wide), key=lambda t: abs(t - 0.6))

def main(root='/tmp/fr', prefix_today='run'):
    today = {n: f'{root}/{prefix_today}_{n}' for n in IMAGES + SYN}
    base = table(today, lambda n: 0.6)
    print('today', sum(sum(c['conds']) for c in base.values()))
    results = []
    for name, prefix in CONFIGS:
        runs = {n: f'{root}/{prefix}_{n}' for n in IMAGES}
        runs.update({n: today[n] for n in SYN})
        for form in ('G', 'S'):
            points, counts = [], {}
            for tau in GRID:
                tau_of = (lambda n, t=tau: t) if form == 'G' else (lambda n, t=tau: t if n in IMAGES else 0.6)
                count, lost = score(base, table(runs, tau_of))
                counts[tau] = (count, lost)
            qualified = [c for c, l in counts.values() if not l and c > 90]
            top = max(qualified) if qualified else None
            best_any = max(counts.items(), key=lambda kv: (kv[1][0], -len(kv[1][1]), -abs(kv[0] - 0.6)))
            tau = plateau([(t, counts[t][0] == top and not counts[t][1]) for t in GRID], top) if top else None
            line = f'{name}-{form}: qualified count {top} at tau {tau}' if top else f'{name}-{form}: none qualifies'
            print(line, f'| highest count {best_any[1][0]} at {best_any[0]} losing {best_any[1][1]}')
            print('   ', ' '.join(f'{t:.2f}:{counts[t][0]}{"" if not counts[t][1] else "-" + str(len(counts[t][1]))}' for t in GRID))
            results.append((name, form, top, tau))
    return results

if __name__ == '__main__':
    main()
