"""Classifies every accepted false loop of the synthetic runs made by run.sh (OUT, default
/tmp/synfp): (a) the hypothesis is a designed twin of the frame's place (one is the near-copy of
the other, or both copy the same place), (b) same place, another visit, farther than the radius,
(c) the camera's recent past (same visit, or within the ground truth's 10-frame window),
(d) other: (d1) the place next to the frame's on the floor plan, (d2) another place of the same
type, (d3) a place of another type. Also: the best precision any tau reaches at the default's
recall (pr.csv), what nn's top hypothesis is on the same frames, and nn's own false loops;
how many false loops fall on a place's first visit (where no true loop exists), how many twin
hypotheses sit at the same spot of the twin (along-track difference <= the radius), how many
first-visit twin frames the world offers, and the precision with the twin hypotheses left out.

  python3 classify.py [OUT] [--list]
"""
import csv, json, math, os, sys
from collections import Counter

OUT = next((a for a in sys.argv[1:] if not a.startswith('--')), '/tmp/synfp')
LIST = '--list' in sys.argv
WINDOW, RADIUS = 10, 1.5
RUNS = [f's{s}-d{d}' for s in (9, 10, 11, 12, 2014) for d in (1, 2, 4)] + ['s8-d2-thumb']


def world(name):
    rows = list(csv.DictReader(open(f'{OUT}/world_{name}.csv')))
    pose = [(float(r['x']), float(r['y'])) for r in rows]
    place = [int(r['place']) for r in rows]
    visit = [int(r['visit']) for r in rows]
    kind = {int(r['place']): int(r['type']) for r in rows}
    twin = {int(r['place']): int(r['twin_of']) for r in rows if r['twin_of']}
    return pose, place, visit, kind, twin


def detections(name, method):
    return {int(r['frame']): r for r in csv.DictReader(open(f'{OUT}/run_{name}/detections.csv'))
            if r['method'] == method}


def classify(i, h, w):
    pose, place, visit, kind, twin = w
    p, q = place[i], place[h]
    d = math.dist(pose[i], pose[h])
    root = lambda x: twin.get(x, x)
    if p == q:
        if visit[i] == visit[h] or i - h <= WINDOW:
            return 'c', d
        return 'b', d
    if root(p) == root(q):
        return 'a', d
    if abs(p - q) == 1:
        return 'd1', d
    return ('d2' if kind[p] == kind[q] else 'd3'), d


def along(i, w):
    """Distance in metres from the start of frame i's place segment (serpentine plan of mod.rs)."""
    p = w[1][i]
    row, col = p // 6, p % 6
    start = col * 14.0 if row % 2 == 0 else (6 - col) * 14.0 - 4.0
    return abs(w[0][i][0] - start)


def first_visits(w):
    first = {}
    for i, v in enumerate(w[2]):
        first.setdefault(w[1][i], v)
    return [w[2][i] == first[w[1][i]] for i in range(len(w[1]))]


def false_accepted(det):
    return [(i, int(r['hypothesis'])) for i, r in det.items()
            if r['accepted'] == 'true' and r['correct'] == 'false']


def best_precision(name, recall):
    pr = [r for r in csv.DictReader(open(f'{OUT}/run_{name}/pr.csv')) if r['method'] == 'l1']
    ok = [float(r['precision']) for r in pr if float(r['recall']) >= recall - 1e-12]
    return max(ok) if ok else float('nan')


def main():
    head = (f"{'run':12} {'acc':>4} {'FP':>3} {'prec':>5} {'rec':>5} {'bestP@rec':>9} | "
            f"{'a':>3} {'b':>3} {'c':>3} {'d1':>3} {'d2':>3} {'d3':>3} | {'b dist (m)':>14} | "
            f"{'twins':>5} | nn top1: {'same':>4} {'right':>5} {'other':>5} acc-same | "
            f"nn FP a/b/c/d | {'1st':>3} {'aAl':>3} {'twin1st':>7} {'P-a':>5}")
    print(head)
    total = Counter()
    for name in RUNS:
        w = world(name)
        l1, nn = detections(name, 'l1'), detections(name, 'nn')
        s = json.load(open(f'{OUT}/run_{name}.json'))['methods']['l1']
        fps = false_accepted(l1)
        cls = [(i, h, *classify(i, h, w)) for i, h in fps]
        c = Counter(k for _, _, k, _ in cls)
        total.update(c)
        bd = sorted(d for _, _, k, d in cls if k == 'b')
        bdist = f'{bd[0]:.1f}-{bd[-1]:.1f}' if bd else '-'
        place = w[1]
        same = right = other = acc_same = 0
        for i, h in fps:
            r = nn.get(i)
            hn = int(r['hypothesis']) if r and r['hypothesis'] else None
            if hn is not None and r['correct'] == 'true':
                right += 1
            elif hn is not None and place[hn] == place[h]:
                same += 1
                acc_same += r['accepted'] == 'true'
            else:
                other += 1
        first = first_visits(w)
        on_first = sum(first[i] for i, _ in fps)
        aligned = sum(1 for i, h, k, _ in cls if k == 'a' and abs(along(i, w) - along(h, w)) <= RADIUS)
        twin_first = sum(1 for i in range(len(place)) if first[i] and place[i] in w[4])
        tp = s['accepted'] - len(fps)
        p_no_a = tp / (s['accepted'] - c['a'])
        nc = Counter(classify(i, h, w)[0][0] for i, h in false_accepted(nn))
        nn_fp = '/'.join(str(nc[k]) for k in 'abcd')
        print(f"{name:12} {s['accepted']:4d} {len(fps):3d} {s['precision']:5.3f} {s['recall']:5.3f} "
              f"{best_precision(name, s['recall']):9.3f} | {c['a']:3d} {c['b']:3d} {c['c']:3d} "
              f"{c['d1']:3d} {c['d2']:3d} {c['d3']:3d} | {bdist:>14} | {len(w[4]):5d} | "
              f"{same:13d} {right:5d} {other:5d} {acc_same:8d} | {nn_fp:>13} | {on_first:3d} {aligned:3d} "
              f"{twin_first:7d} {p_no_a:5.3f}")
        if LIST:
            for i, h, k, d in cls:
                print(f'    frame {i} -> {h}: {k} places {place[i]}->{place[h]} {d:.2f} m')
    print('all runs:', dict(sorted(total.items())))


main()
