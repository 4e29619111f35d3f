"""Replays the chain rule of decision 23-loop-chain-length from `loops --chain-bonus 0` records.

Records: PREFIX_SET/detections.csv and summary.json (PREFIX defaults to /tmp/cl0, as written by
`OUT=/tmp/cl0 python3 harness.py --chain-bonus 0`).

  python3 simulate.py grid [statistics]      the choice grid (min only, or min/mean/median)
  python3 simulate.py cell SETS DELTA C CAP K GAPS [BASE]   one cell on some sets

A chain link is (hypothesis, tau limit or None, frame). A frame's hypothesis continues the chain
when it lies at most STEP columns per frame elapsed from the last link, on the side of the
chain's earlier steps. GAPS: a continuing frame refused by a test that does not read tau joins
without a limit. K: up to K consecutive frames that do not continue are skipped. A chain of n
links, m required steps, lifts the frame's limit to BASE(limits of its last m + 1 links) +
DELTA * min((n - 1) / m, CAP) when its hypothesis moved over those links.

With K 0, GAPS off, CAP 1, BASE min it is today's rule: it reproduces the binary's records on
the eight choice sequences (harness-defaults.txt) and the two held-out ones.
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
SETS = ['corr-hog', 'corr-gist', 'corr-thumb', 'gpl-hog', 'gpl-gist', 'syn1', 'syn2', 'syn4']
PREFIX = os.environ.get('PREFIX', '/tmp/cl0')


def load(name):
    rows = [r for r in csv.DictReader(open(f'{PREFIX}_{name}/detections.csv')) if r['method'] == 'l1']
    summary = json.load(open(f'{PREFIX}_{name}/summary.json'))['methods']['l1']
    records = []
    for r in rows:
        h = int(r['hypothesis']) if r['hypothesis'] else None
        t = float(r['tau_limit']) if r['tau_limit'] else None
        rp = int(r['recent_past']) if r['recent_past'] else None
        records.append((h, t, rp, r['correct'] == 'true', int(r['frame'])))
    return records, summary


def base_of(limits, base):
    if base == 'min':
        return min(limits)
    if base == 'mean':
        return sum(limits) / len(limits)
    return sorted(limits)[len(limits) // 2]


def simulate(records, delta, c=1.25, cap=1.0, skip=0, gaps=False, base='min'):
    direction, links, out, missed, previous = 0, [], [], 0, None
    for h, t, rp, ok, frame in records:
        before, previous = previous, h
        cont, sign = False, 0
        if h is not None and links:
            dh, df = h - links[-1][0], frame - links[-1][2]
            sign = (dh > 0) - (dh < 0)
            cont = abs(dh) <= STEP * df and (sign == 0 or direction == 0 or sign == direction)
        usable = h is not None and (t is not None or (gaps and cont))
        if usable and cont:
            if direction == 0 and sign != 0:
                direction = sign
            links.append((h, t, frame))
            missed = 0
        elif links and missed < skip:
            missed += 1
            out.append((t, ok))
            continue
        elif usable:
            # A chain that starts after a refused frame takes its side from the step from
            # that frame's hypothesis, as the binary does; one that restarts at a jump or a
            # turn has no side yet.
            step = h - before if not links and before is not None else None
            turned = step is None or abs(step) > STEP
            direction = 0 if turned else (step > 0) - (step < 0)
            links, missed = [(h, t, frame)], 0
        else:
            links, direction, missed = [], 0, 0
            out.append((t, ok))
            continue
        m = math.ceil(c * (rp if rp is not None else 10) / RECENT_SPAN)
        memory = math.ceil(c * MAX_WINDOW / RECENT_SPAN) + 1
        del links[:max(0, len(links) - memory)]
        lifted = t
        if t is not None and len(links) >= m + 1:
            window = links[-(m + 1):]
            if window[0][0] != h:
                limits = [l for _, l, _ in window if l is not None]
                chained = base_of(limits, base) + delta * min((len(links) - 1) / m, cap)
                lifted = max(t, chained)
        out.append((lifted, ok))
    return out


def score(out, summary):
    accepted = [ok for limit, ok in out if limit is not None and limit >= TAU]
    tp = sum(accepted)
    precision = tp / len(accepted) if accepted else 0.0
    recall = tp / summary['frames_with_loop']
    best = summary['best_recall_at_precision_90']
    ratio = recall / best if best else 0.0
    return len(accepted), precision, recall, best, ratio, precision >= 0.9 and ratio >= 0.7


def run(sets, **cell):
    return {s: score(simulate(RECORDS[s][0], **cell), RECORDS[s][1]) for s in sets}


def line(result):
    met = sum(v[5] for v in result.values())
    low = min(v[1] for v in result.values())
    text = ' '.join(f"{k}:{v[1]:.3f}/{v[4]:.2f}{'*' if v[5] else ''}" for k, v in result.items())
    return met, low, text


def grid(bases):
    rows = []
    for base in bases:
        for gaps in (False, True):
            for skip in (0, 1, 2):
                for cap in (1, 2, 3):
                    for delta in (0.15, 0.2, 0.25, 0.3, 0.35):
                        for c in (1.0, 1.25, 1.5):
                            cell = dict(delta=delta, c=c, cap=cap, skip=skip, gaps=gaps, base=base)
                            met, low, text = line(run(SETS, **cell))
                            rows.append((met, low, cell, text))
    # Most targets met, then the largest smallest precision, then the simplest cell.
    rows.sort(key=lambda r: (-r[0], -r[1], r[2]['gaps'], r[2]['skip'], r[2]['cap'],
                             r[2]['base'] != 'min', r[2]['delta'], abs(r[2]['c'] - 1.25)))
    counts = {}
    for r in rows:
        counts[r[0]] = counts.get(r[0], 0) + 1
    print('cells by targets met (of 8):', dict(sorted(counts.items(), reverse=True)))
    for met, low, cell, text in rows[:20]:
        print(met, f'{low:.4f}', cell)
        print('   ', text)


if __name__ == '__main__':
    if sys.argv[1] == 'grid':
        RECORDS = {s: load(s) for s in SETS}
        grid(['min', 'mean', 'median'] if sys.argv[2:] == ['statistics'] else ['min'])
    else:
        names = sys.argv[2].split(',')
        RECORDS = {s: load(s) for s in names}
        d, c, cap, k, g = sys.argv[3:8]
        base = sys.argv[8] if len(sys.argv) > 8 else 'min'
        result = run(names, delta=float(d), c=float(c), cap=float(cap), skip=int(k),
                     gaps=g in ('1', 'on', 'true'), base=base)
        for name, (a, p, r, b, ratio, met) in result.items():
            print(f"{name:10} acc {a:4d} P {p:.3f} R {r:.3f} best {b:.3f} ratio {ratio:.2f} {'met' if met else '-'}")
