"""Replays round 4's families (decision 23-loop-round4) from `--chain-bonus 0` records of the study
build (diag-column.patch), PREFIX_SET folders (default /tmp/r4/x0).

  python3 simulate.py grid [second]        the 216 cells against the ten conditions (+ F's 120)
  python3 simulate.py cell FAMILY OPINION X DELTA C   one cell (X: f for b/f, s for c1/c2; C is c' for f)
  python3 simulate.py check DEFAULTS_PREFIX   today's cell against the binary's default records

diag: gate;share;prev;rival;rival_score;code_best;code_second;v1;v2;cos_best;cos_v;cos_h;own_limit
"""
import csv, json, math, os, sys

TAU, STEP, RECENT_SPAN, MAX_WINDOW, BONUS = 0.6, 3, 10.0, 300, 0.15
SETS = ['corr-hog', 'corr-gist', 'corr-thumb', 'gpl-hog', 'gpl-gist', 'syn1', 'syn2', 'syn4', 's8']
FLOOR = {s: 0.9 for s in SETS} | {'s8': 0.8}
PREFIX = os.environ.get('PREFIX', '/tmp/r4/x0')
OPINIONS = ['code', 'cos', 'both', 'nn']


def near(a, h):
    return a is not None and h is not None and abs(a - h) <= STEP


def load(name, prefix=PREFIX):
    rows = list(csv.DictReader(open(f'{prefix}_{name}/detections.csv')))
    l1 = [r for r in rows if r['method'] == 'l1']
    nn = {int(r['frame']): (int(r['hypothesis']) if r['hypothesis'] else None) for r in rows if r['method'] == 'nn'}
    summary = json.load(open(f'{prefix}_{name}/summary.json'))['methods']['l1']
    out = []
    for r in l1:
        h = int(r['hypothesis']) if r['hypothesis'] else None
        t = float(r['tau_limit']) if r['tau_limit'] else None
        rp = int(r['recent_past']) if r['recent_past'] else None
        g = (r.get('diag') or '').split(';')
        rec = dict(h=h, t=t, rp=rp, ok=r['correct'] == 'true', frame=int(r['frame']))
        if len(g) >= 13:
            code = int(g[5]) if g[5] else None
            cos = int(g[9]) if g[9] else None
            rec.update(gate=g[0], share=float(g[1]), raw=float(g[12]),
                       agree=dict(code=near(code, h), cos=near(cos, h), both=near(code, h) and near(cos, h),
                                  nn=near(nn.get(rec['frame']), h)))
        out.append(rec)
    return out, summary


def sign(x):
    return (x > 0) - (x < 0)


def simulate(records, family=None, opinion=None, x=None, delta=0.0, c=1.25, cf=None):
    """The lifted limit of every frame (None: no limit). Family f: c stays, cf is c'."""
    direction, links, out, last = 0, [], [], None
    memory = math.ceil(max(c, cf or 0) * MAX_WINDOW / RECENT_SPAN) + 1
    for r in records:
        h, t, rp = r['h'], r['t'], r['rp']
        before, last = last, h
        agree = r['agree'][opinion] if opinion and 'agree' in r else False
        if family == 'e' and t is None and r.get('gate') == 'consistency' and agree and r['raw'] >= 0:
            t = r['raw']
        if t is None or h is None:
            direction, links = 0, []
            out.append(t)
            continue
        step = h - before if before is not None else None
        if step is not None and abs(step) <= STEP and (sign(step) == 0 or direction == 0 or sign(step) == direction):
            if direction == 0:
                direction = sign(step)
            links.append((h, t, r))
        else:
            direction, links = 0, [(h, t, r)]
        del links[:max(0, len(links) - memory)]
        lifted = t
        m = math.ceil(c * (rp if rp is not None else 10) / RECENT_SPAN)
        start = len(links) - (m + 1)
        if start >= 0 and links[start][0] != h:
            window = links[start:]
            lowest = min(l for _, l, _ in window)
            bonus = BONUS
            if family == 'b' and sum(w['agree'][opinion] for _, _, w in window) >= x * len(window):
                bonus = delta
            if family == 'c2' and all(w['share'] >= x for _, _, w in window):
                bonus = delta
            lifted = max(t, lowest + bonus)
        if family == 'f':
            mf = math.ceil(cf * (rp if rp is not None else 10) / RECENT_SPAN)
            sf = len(links) - (mf + 1)
            if sf >= 0 and links[sf][0] != h:
                window = links[sf:]
                if sum(w['agree'][opinion] for _, _, w in window) >= x * len(window):
                    lifted = max(lifted, min(l for _, l, _ in window) + delta)
        if family in ('a', 'e') and agree:
            lifted = max(lifted, t + delta)
        if family == 'c1' and r['share'] >= x:
            lifted = max(lifted, t + delta)
        out.append(lifted)
    return out


def score(records, summary, out):
    accepted = [r['ok'] for r, limit in zip(records, out) if limit is not None and limit >= TAU]
    tp = sum(accepted)
    precision = tp / len(accepted) if accepted else 0.0
    best = summary['best_recall_at_precision_90']
    return len(accepted), precision, (tp / summary['frames_with_loop']) / best if best else 0.0


def prop(cell):
    (short, _), (both, _) = RECORDS['propK5'], RECORDS['propK5L10']
    s_out, b_out = simulate(short, **cell), simulate(both, **cell)
    bad = gained = 0
    for s, b, sl, bl in zip(short, both, s_out, b_out):
        if s['h'] == b['h']:
            sa, ba = sl is not None and sl >= TAU, bl is not None and bl >= TAU
            bad += sa and not ba
            gained += ba and not sa
    return bad, gained


def evaluate(cell):
    result = {}
    for s in SETS:
        records, summary = RECORDS[s]
        a, p, ratio = score(records, summary, simulate(records, **cell))
        result[s] = (a, p, ratio, p >= FLOOR[s] and ratio >= 0.7)
    bad, gained = prop(cell)
    met = sum(v[3] for v in result.values()) + (bad == 0 and gained > 0)
    margin = min(v[1] - FLOOR[s] for s, v in result.items())
    return met, margin, result, (bad, gained)


def cells_f():
    for o in OPINIONS:
        for f in (1.0, 0.5):
            for cf in (0.5, 0.75, 1.0):
                for d in (0.15, 0.20, 0.25, 0.30, 0.35):
                    yield dict(family='f', opinion=o, x=f, cf=cf, delta=d)


def cells():
    for o in OPINIONS:
        for d in (0.05, 0.10, 0.15, 0.20, 0.25, 0.30):
            yield dict(family='a', opinion=o, delta=d)
    for s in (0.15, 0.20, 0.25, 0.30):
        for d in (0.1, 0.2, 0.3):
            yield dict(family='c1', x=s, delta=d)
    for o in OPINIONS:
        for d in (0.0, 0.10, 0.20):
            yield dict(family='e', opinion=o, delta=d)
    for o in OPINIONS:
        for f in (1.0, 0.5):
            for d in (0.20, 0.25, 0.30, 0.35, 0.45):
                for c in (1.0, 1.25, 1.5):
                    yield dict(family='b', opinion=o, x=f, delta=d, c=c)
    for s in (0.15, 0.20, 0.25, 0.30):
        for d in (0.25, 0.30, 0.35, 0.45):
            for c in (1.0, 1.25, 1.5):
                yield dict(family='c2', x=s, delta=d, c=c)


FAMILY_ORDER = ['a', 'c1', 'e', 'b', 'c2', 'f']


def order(row):
    met, margin, cell, _ = row
    return (-met, -margin, FAMILY_ORDER.index(cell['family']),
            OPINIONS.index(cell['opinion']) if cell.get('opinion') else 0,
            -cell.get('x', 0) if cell['family'] == 'f' else 0, -cell.get('cf', 0), cell['delta'],
            abs(cell.get('c', 1.25) - 1.25))


def text(result, property_):
    sets = ' '.join(f"{k}:{v[1]:.3f}/{v[2]:.2f}{'*' if v[3] else ''}" for k, v in result.items())
    return f'{sets} property:{property_[0]}bad/{property_[1]}gained'


def grid(second=False):
    rows = []
    for cell in list(cells()) + (list(cells_f()) if second else []):
        met, margin, result, property_ = evaluate(cell)
        rows.append((met, margin, cell, text(result, property_), result, property_))
    rows.sort(key=lambda r: order(r[:4]))
    counts = {}
    for r in rows:
        counts[r[0]] = counts.get(r[0], 0) + 1
    print(f'{len(rows)} cells by conditions met (of 10):', dict(sorted(counts.items(), reverse=True)))
    for met, margin, cell, line, _, _ in rows[:30]:
        print(met, f'{margin:+.4f}', cell)
        print('   ', line)
    print()
    print('Frontier: per family, the best smallest gardens-point-loop ratio over cells holding the')
    print('guard world (P >= 0.8), the property, and (second number) also the other six sets')
    for fam in FAMILY_ORDER:
        best1 = best2 = (0, None)
        for met, margin, cell, line, res, pr in rows:
            if cell['family'] != fam:
                continue
            g = min(res['gpl-hog'][2], res['gpl-gist'][2]) if res['gpl-hog'][1] >= 0.9 and res['gpl-gist'][1] >= 0.9 else 0
            if res['s8'][3] and pr[0] == 0 and pr[1] > 0:
                if g > best1[0]:
                    best1 = (g, cell)
                others = all(res[s][3] for s in SETS if not s.startswith('gpl'))
                if others and g > best2[0]:
                    best2 = (g, cell)
        print(f'{fam:3} guard+property {best1[0]:.2f} {best1[1]}')
        print(f'{"":3} +other six      {best2[0]:.2f} {best2[1]}')


def check(defaults):
    for s in SETS + ['propK5', 'propK5L10']:
        records, _ = RECORDS[s]
        out = simulate(records)
        binary, _ = load(s, defaults)
        diff = [r['frame'] for r, limit, b in zip(records, out, binary)
                if (limit is None) != (b['t'] is None) or (limit is not None and abs(limit - b['t']) > 1e-9)]
        print(f'{s:10} frames {len(records)} differing {len(diff)} {diff[:10]}')


if __name__ == '__main__':
    RECORDS = {s: load(s) for s in SETS + ['propK5', 'propK5L10']}
    if sys.argv[1] == 'grid':
        grid(sys.argv[2:] == ['second'])
    elif sys.argv[1] == 'check':
        check(sys.argv[2])
    else:
        family, opinion, x, d, c = sys.argv[2:7]
        cell = dict(family=family, opinion=None if opinion == '-' else opinion,
                    x=float(x), delta=float(d), c=float(c))
        if family == 'f':
            cell = cell | dict(c=1.25, cf=float(c))
        met, margin, result, property_ = evaluate(cell)
        print(f'{met}/10 conditions, smallest precision margin {margin:+.4f}')
        for name, (a, p, ratio, ok) in result.items():
            print(f"{name:10} acc {a:4d} P {p:.3f} ratio {ratio:.2f} {'met' if ok else '-'}")
        print(f'property: {property_[0]} frames lost, {property_[1]} gained')
