"""Replays the evidence families of decision 23-loop-chain-evidence from `--chain-bonus 0` records.

Records: PREFIX_SET/detections.csv (with the study build's `rival` column, rival-column.patch)
and summary.json; PREFIX defaults to /tmp/ce0, as written by
`PREFIX=/tmp/ce0 sh ../2026-12-24-loop-chain-bridge/records.sh` with the study build.

  python3 simulate.py grid [second]            the 123 cells against the ten conditions (with
                                               the second family's 72: m1p, m2p)
  python3 simulate.py cell FAMILY X DELTA C    one cell (FAMILY m1 | m2 | n | m1p | m2p; X is rho or p)
  python3 simulate.py check DEFAULTS_PREFIX    today's cell against the binary's default records

Today's chain (chain.rs): a frame with a limit joins when its hypothesis lies at most STEP
columns from the previous frame's, on the chain's side; else the chain restarts at it (empty
when the frame has no limit). A chain of m + 1 links, m = ceil(c * recent past / RECENT_SPAN),
whose hypothesis moved over them, lifts the limit to max(own, smallest of the m + 1 + bonus).
m1: a frame whose margin ratio S / R is at least rho gets max(lifted, own + delta).
m2: the bonus is delta instead of 0.15 when all m + 1 links have S / R >= rho.
m1p, m2p: m1, m2 with a frame without rival (R = 0) read as ratio 0.
n:  the bonus is delta instead of 0.15 when the window's smallest limit is at least the
    p-quantile of the null (limits of earlier frames at which the chain restarted; >= 20 of them).
"""
import csv
import json
import math
import os
import sys

TAU = 0.6
STEP = 3
RECENT_SPAN = 10.0
MAX_WINDOW = 300
BONUS = 0.15
NULL_MIN = 20
SETS = ['corr-hog', 'corr-gist', 'corr-thumb', 'gpl-hog', 'gpl-gist', 'syn1', 'syn2', 'syn4', 's8']
FLOOR = {s: 0.9 for s in SETS} | {'s8': 0.8}
PREFIX = os.environ.get('PREFIX', '/tmp/ce0')


def load(name, prefix=PREFIX):
    rows = [r for r in csv.DictReader(open(f'{prefix}_{name}/detections.csv')) if r['method'] == 'l1']
    summary = json.load(open(f'{prefix}_{name}/summary.json'))['methods']['l1']
    records = []
    for r in rows:
        h = int(r['hypothesis']) if r['hypothesis'] else None
        t = float(r['tau_limit']) if r['tau_limit'] else None
        rp = int(r['recent_past']) if r['recent_past'] else None
        s, rival = float(r['score']), float(r.get('rival') or 0.0)
        ratio = s / rival if rival > 0 else math.inf
        records.append((h, t, rp, r['correct'] == 'true', int(r['frame']), ratio))
    return records, summary


def sign(x):
    return (x > 0) - (x < 0)


def quantile(values, p):
    ordered = sorted(values)
    return ordered[max(0, math.ceil(p * len(ordered)) - 1)]


def simulate(records, family=None, x=None, delta=BONUS, c=1.25):
    """The lifted limit of every frame (None: no limit)."""
    direction, links, out, last, null = 0, [], [], None, []
    memory = math.ceil(c * MAX_WINDOW / RECENT_SPAN) + 1
    primed = family in ('m1p', 'm2p')
    family = family[:2] if primed else family
    for h, t, rp, ok, frame, ratio in records:
        before, last = last, h
        if primed and math.isinf(ratio):
            ratio = 0.0
        if t is None or h is None:
            direction, links = 0, []
            out.append(t)
            continue
        step = h - before if before is not None else None
        compatible = step is not None and abs(step) <= STEP and (
            sign(step) == 0 or direction == 0 or sign(step) == direction)
        if compatible:
            if direction == 0:
                direction = sign(step)
            links.append((h, t, ratio))
        else:
            direction, links = 0, [(h, t, ratio)]
        del links[:max(0, len(links) - memory)]
        lifted = t
        m = math.ceil(c * (rp if rp is not None else 10) / RECENT_SPAN)
        start = len(links) - (m + 1)
        if start >= 0 and links[start][0] != h:
            window = links[start:]
            lowest = min(l for _, l, _ in window)
            bonus = BONUS
            if family == 'm2' and all(r >= x for _, _, r in window):
                bonus = delta
            if family == 'n' and len(null) >= NULL_MIN and lowest >= quantile(null, x):
                bonus = delta
            lifted = max(t, lowest + bonus)
        if family == 'm1' and ratio >= x:
            lifted = max(lifted, t + delta)
        if len(links) == 1:
            null.append(t)
        out.append(lifted)
    return out


def score(records, summary, out):
    accepted = [r[3] for r, limit in zip(records, out) if limit is not None and limit >= TAU]
    tp = sum(accepted)
    precision = tp / len(accepted) if accepted else 0.0
    recall = tp / summary['frames_with_loop']
    best = summary['best_recall_at_precision_90']
    return len(accepted), precision, recall / best if best else 0.0


def prop(cell):
    """The property test: (violations, gained) between K = 5 alone and K = 5 with L = 10."""
    (short, _), (both, _) = RECORDS['propK5'], RECORDS['propK5L10']
    s_out, b_out = simulate(short, **cell), simulate(both, **cell)
    bad, gained = 0, 0
    for s, b, sl, bl in zip(short, both, s_out, b_out):
        if s[0] == b[0]:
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


def text(result, property_):
    sets = ' '.join(f"{k}:{v[1]:.3f}/{v[2]:.2f}{'*' if v[3] else ''}" for k, v in result.items())
    return f'{sets} property:{property_[0]}bad/{property_[1]}gained'


def cells(second=False):
    if second:
        for rho in (2, 3, 4, 5):
            for delta in (0.1, 0.2, 0.3):
                yield dict(family='m1p', x=rho, delta=delta, c=1.25)
        for cell in cells():
            if cell['family'] == 'm2':
                yield cell | {'family': 'm2p'}
        return
    for rho in (1.1, 1.25, 1.5, 2, 3):
        for delta in (0.1, 0.2, 0.3):
            yield dict(family='m1', x=rho, delta=delta, c=1.25)
    for rho in (1.1, 1.25, 1.5, 2, 3):
        for delta in (0.25, 0.3, 0.35, 0.45):
            for c in (1.0, 1.25, 1.5):
                yield dict(family='m2', x=rho, delta=delta, c=c)
    for p in (0.5, 0.75, 0.9, 0.95):
        for delta in (0.25, 0.3, 0.35, 0.45):
            for c in (1.0, 1.25, 1.5):
                yield dict(family='n', x=p, delta=delta, c=c)


def order(row):
    met, margin, cell, _ = row
    return (-met, -margin, ['m1', 'm1p', 'm2', 'm2p', 'n'].index(cell['family']), -cell['x'], cell['delta'],
            abs(cell['c'] - 1.25))


def grid(second=False):
    rows = []
    for cell in list(cells()) + (list(cells(True)) if second else []):
        met, margin, result, property_ = evaluate(cell)
        rows.append((met, margin, cell, text(result, property_)))
    rows.sort(key=order)
    counts = {}
    for r in rows:
        counts[r[0]] = counts.get(r[0], 0) + 1
    print(f'{len(rows)} cells by conditions met (of 10):', dict(sorted(counts.items(), reverse=True)))
    for met, margin, cell, line in rows[:30]:
        print(met, f'{margin:+.4f}', cell)
        print('   ', line)
    return rows


def check(defaults):
    """Today's cell replayed against the binary's default records, frame by frame."""
    for s in SETS + ['propK5', 'propK5L10']:
        records, _ = RECORDS[s]
        out = simulate(records)
        binary, _ = load(s, defaults)
        diff = [r[4] for r, limit, b in zip(records, out, binary)
                if (limit is not None and limit >= TAU) != (b[1] is not None and b[1] >= TAU)
                or (limit is None) != (b[1] is None)
                or (limit is not None and abs(limit - b[1]) > 1e-9)]
        print(f'{s:10} frames {len(records)} differing {len(diff)} {diff[:10]}')


if __name__ == '__main__':
    RECORDS = {s: load(s) for s in SETS + ['propK5', 'propK5L10']}
    if sys.argv[1] == 'grid':
        grid(sys.argv[2:] == ['second'])
    elif sys.argv[1] == 'check':
        check(sys.argv[2])
    else:
        family, x, d, c = sys.argv[2:6]
        cell = dict(family=family, x=float(x), delta=float(d), c=float(c))
        met, margin, result, property_ = evaluate(cell)
        print(f'{met}/10 conditions, smallest precision margin {margin:+.4f}')
        for name, (a, p, ratio, ok) in result.items():
            print(f"{name:10} acc {a:4d} P {p:.3f} ratio {ratio:.2f} {'met' if ok else '-'}")
        print(f'property: {property_[0]} frames lost, {property_[1]} gained')
