"""Conditions lost and gained by a candidate against today's defaults: compare.py BASE CAND
(two harness.py outputs; a condition is one letter of the `met` column)."""
import sys
def read(path):
    rows = {}
    for line in open(path):
        f = line.split()
        if len(f) > 10 and f[0] != 'set':
            rows[f[0]] = f[-1]
    return rows
base, cand = read(sys.argv[1]), read(sys.argv[2])
lost = [(s, 'PRAN0'[i]) for s in base for i in range(5) if base[s][i] != '.' and cand[s][i] == '.']
gained = [(s, 'PRAN0'[i]) for s in base for i in range(5) if base[s][i] == '.' and cand[s][i] != '.']
met = lambda r: sum(c != '.' for v in r.values() for c in v)
print(f"met {met(base)} -> {met(cand)}; lost {len(lost)}: {' '.join(f'{s}:{c}' for s, c in lost)}")
print(f"gained {len(gained)}: {' '.join(f'{s}:{c}' for s, c in gained)}")
