"""What a cell gains over today's cell, per set: the frames newly accepted, true and false, with
the quartiles of their margin ratio S / R (python3 gained.py FAMILY X DELTA C)."""
import sys
import simulate
from separation import quartiles

family, x, d, c = sys.argv[1:5]
cell = dict(family=family, x=float(x), delta=float(d), c=float(c))
print('cell', cell)
for s in simulate.SETS:
    records, _ = simulate.load(s)
    today, new = simulate.simulate(records), simulate.simulate(records, **cell)
    gained = [r for r, a, b in zip(records, today, new)
              if (b is not None and b >= simulate.TAU) and not (a is not None and a >= simulate.TAU)]
    true, false = [r[5] for r in gained if r[3]], [r[5] for r in gained if not r[3]]
    print(f'{s:10} gained true {len(true):3} (S/R {quartiles(true):>15})  false {len(false):3} (S/R {quartiles(false):>15})')
