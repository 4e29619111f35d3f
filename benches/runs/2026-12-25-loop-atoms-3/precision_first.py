"""Round 4 of decision 23-loop-atoms (written after rounds 1-3 were seen): every round-3 form and
τ ranked by the number of choice runs with precision ≥ 0.9, then by the count of all conditions;
prints the top rows and the precision conditions each loses against today."""
from sweep import CONFIGS, GRID, IMAGES, SYN, table

today = {n: f'/tmp/fr/run_{n}' for n in IMAGES + SYN}
base = table(today, lambda n: 0.6)
rows = []
for name, prefix in CONFIGS:
    runs = {n: f'/tmp/fr/{prefix}_{n}' for n in IMAGES}
    runs.update({n: today[n] for n in SYN})
    for form in ('G', 'S'):
        for tau in GRID:
            t = table(runs, (lambda n, t=tau: t) if form == 'G' else (lambda n, t=tau: t if n in IMAGES else 0.6))
            p = sum(c['conds'][0] for c in t.values())
            count = sum(sum(c['conds']) for c in t.values())
            p_lost = [n for n in base if base[n]['conds'][0] and not t[n]['conds'][0]]
            rows.append((p, count, f'{name}-{form}', tau, p_lost))
print('today', sum(c['conds'][0] for c in base.values()), 'precision conditions,',
      sum(sum(c['conds']) for c in base.values()), 'in all')
for p, count, form, tau, lost in sorted(rows, key=lambda r: (-r[0], -r[1]))[:25]:
    print(f'{form:8} tau {tau:.2f}: precision met on {p} of 20, count {count}, precision lost {lost}')
