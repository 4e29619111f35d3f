"""Replays the chain family of decision 23-loop-chain-bridge from `loops --chain-bonus 0` records.

Records: PREFIX_SET/detections.csv and summary.json (PREFIX defaults to /tmp/cb0, as written by
`records.sh`).

  python3 simulate.py grid [tolerance]         the choice grid (270 cells, the ten conditions;
                                               with the second family's 360 at r 2 and 3)
  python3 simulate.py cell DELTA C BRIDGE K SPAN LIFT [R]   one cell on the nine sets and the property
  python3 simulate.py check DEFAULTS_PREFIX    today's cell against the binary's default records

A link is (hypothesis, tau limit or None, frame). A frame with a limit joins when its hypothesis
lies at most STEP columns from the previous frame's, on the chain's side (today's rule). The
chain's line is its mean step per frame from its oldest to its newest link; a hypothesis is on
it when within 1 column of the newest link's plus that step times the frames elapsed. BRIDGE: a
refused frame (hypothesis, no limit) on the line joins without a limit. K: up to K consecutive
frames that do not join are skipped; the next joins only on the line. SPAN 'limited': only links
with a limit count among the m + 1 a chain needs. LIFT 'line': only a link on the line of the
links before it is lifted. A lifted limit is max(own, smallest limit of the window + DELTA) when
the hypothesis moved over the window.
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
SETS = ['corr-hog', 'corr-gist', 'corr-thumb', 'gpl-hog', 'gpl-gist', 'syn1', 'syn2', 'syn4', 's8']
FLOOR = {s: 0.9 for s in SETS} | {'s8': 0.8}
PREFIX = os.environ.get('PREFIX', '/tmp/cb0')


def load(name, prefix=PREFIX):
    rows = [r for r in csv.DictReader(open(f'{prefix}_{name}/detections.csv')) if r['method'] == 'l1']
    summary = json.load(open(f'{prefix}_{name}/summary.json'))['methods']['l1']
    records = []
    for r in rows:
        h = int(r['hypothesis']) if r['hypothesis'] else None
        t = float(r['tau_limit']) if r['tau_limit'] else None
        rp = int(r['recent_past']) if r['recent_past'] else None
        records.append((h, t, rp, r['correct'] == 'true', int(r['frame'])))
    return records, summary


def sign(x):
    return (x > 0) - (x < 0)


def on_line(links, h, frame, r=1):
    if len(links) < 2:
        return False
    (h0, _, f0), (h1, _, f1) = links[0], links[-1]
    speed = (h1 - h0) / (f1 - f0)
    return abs(h - (h1 + speed * (frame - f1))) <= r


def simulate(records, delta=0.15, c=1.25, bridge=False, k=0, span='all', lift='any', r=1):
    """The lifted limit of every frame (None: no limit)."""
    direction, links, out, missed, last = 0, [], [], 0, None
    for h, t, rp, ok, frame in records:
        before, last = last, h
        step = h - before if h is not None and before is not None else None
        near = step is not None and abs(step) <= STEP
        compatible = near and (sign(step) == 0 or direction == 0 or sign(step) == direction)
        line = h is not None and on_line(links, h, frame, r)
        if t is not None and h is not None and ((missed == 0 and compatible) or (missed > 0 and line)):
            if direction == 0 and missed == 0:
                direction = sign(step)
            links.append((h, t, frame))
            missed = 0
        elif bridge and t is None and line:
            links.append((h, None, frame))
            missed = 0
        elif links and missed < k:
            missed += 1
            out.append(t)
            continue
        elif t is not None and h is not None:
            direction, links, missed = 0, [(h, t, frame)], 0
        else:
            direction, links, missed = 0, [], 0
            out.append(t)
            continue
        memory = math.ceil(c * MAX_WINDOW / RECENT_SPAN) + 1
        del links[:max(0, len(links) - memory)]
        lifted = t
        if t is not None:
            m = math.ceil(c * (rp if rp is not None else 10) / RECENT_SPAN)
            if span == 'all':
                start = len(links) - (m + 1)
            else:
                with_limit = [i for i, l in enumerate(links) if l[1] is not None]
                start = with_limit[-(m + 1)] if len(with_limit) >= m + 1 else -1
            if start >= 0 and links[start][0] != h and (lift == 'any' or on_line(links[:-1], h, frame, r)):
                lowest = min(l for _, l, _ in links[start:] if l is not None)
                lifted = max(t, lowest + delta)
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
        for cell in cells():
            if cell['bridge']:
                for r in (2, 3):
                    yield cell | {'r': r}
        return
    for bridge in (False, True):
        for k in (0, 1, 2):
            for span in (('all', 'limited') if bridge else ('all',)):
                for lift in ('any', 'line'):
                    for delta in (0.15, 0.2, 0.25, 0.3, 0.35):
                        for c in (1.0, 1.25, 1.5):
                            yield dict(delta=delta, c=c, bridge=bridge, k=k, span=span, lift=lift)


def grid(second=False):
    rows = []
    for cell in list(cells()) + (list(cells(True)) if second else []):
        met, margin, result, property_ = evaluate(cell)
        rows.append((met, margin, cell, text(result, property_)))
    rows.sort(key=lambda r: (-r[0], -r[1], r[2]['bridge'], r[2]['k'], r[2]['span'] != 'all',
                             r[2]['lift'] != 'any', r[2]['delta'], abs(r[2]['c'] - 1.25),
                             r[2].get('r', 1)))
    counts = {}
    for r in rows:
        counts[r[0]] = counts.get(r[0], 0) + 1
    print(f'{len(rows)} cells by conditions met (of 10):', dict(sorted(counts.items(), reverse=True)))
    for met, margin, cell, line in rows[:25]:
        print(met, f'{margin:+.4f}', cell)
        print('   ', line)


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
        grid(sys.argv[2:] == ['tolerance'])
    elif sys.argv[1] == 'check':
        check(sys.argv[2])
    else:
        d, c, b, k, span, lift = sys.argv[2:8]
        cell = dict(delta=float(d), c=float(c), bridge=b in ('1', 'on', 'true'), k=int(k),
                    span=span, lift=lift, r=float(sys.argv[8]) if len(sys.argv) > 8 else 1)
        met, margin, result, property_ = evaluate(cell)
        print(f'{met}/10 conditions, smallest precision margin {margin:+.4f}')
        for name, (a, p, ratio, ok) in result.items():
            print(f"{name:10} acc {a:4d} P {p:.3f} ratio {ratio:.2f} {'met' if ok else '-'}")
        print(f'property: {property_[0]} frames lost, {property_[1]} gained')
