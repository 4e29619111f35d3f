"""Frames a cell accepts that today's cell refuses (and the reverse), with their neighbours.
  python3 gained.py SET FAMILY OPINION X DELTA C"""
import sys
import simulate as S
name, family, opinion, x, d, c = sys.argv[1:7]
cell = dict(family=family, opinion=None if opinion == '-' else opinion, x=float(x), delta=float(d), c=float(c))
if family == 'f':
    cell |= dict(c=1.25, cf=float(c))
records, summary = S.load(name)
base, new = S.simulate(records), S.simulate(records, **cell)
acc = lambda l: l is not None and l >= S.TAU
ok = {r['frame']: r for r in records}
for r, b, n in zip(records, base, new):
    if acc(n) != acc(b):
        f = r['frame']
        ctx = ' '.join(f"{ok[g]['h']}{'+' if ok[g]['ok'] else '-'}" for g in range(f - 2, f + 3) if g in ok)
        print(f"{'gained' if acc(n) else 'lost  '} {f:5d} -> {r['h']:5d} {'TRUE ' if r['ok'] else 'false'} "
              f"own {r['t']} share {r.get('share'):.2f} agree {r['agree']}  ctx[{ctx}]")
