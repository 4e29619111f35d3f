"""The frontier of the grids: for each family, the best gardens-point-loop ratios over all cells,
over the cells that hold the guard world and the property, and over those that also hold the
other seven sets (`python3 frontier.py`)."""
import simulate as S

S.RECORDS = {s: S.load(s) for s in S.SETS + ['propK5', 'propK5L10']}
rows = []
for cell in list(S.cells()) + list(S.cells(True)):
    met, margin, result, (bad, gained) = S.evaluate(cell)
    rows.append((cell, result, bad == 0 and gained > 0))


def best(name, keep):
    kept = [(min(r['gpl-hog'][2], r['gpl-gist'][2]), c, r) for c, r, p in rows if keep(c, r, p)]
    gpl, cell, r = max(kept, key=lambda x: x[0])
    hog, gist = r['gpl-hog'], r['gpl-gist']
    print(f'{name}: {len(kept)} cells; best min gardens-point-loop ratio {gpl:.2f} '
          f'(hog {hog[1]:.3f}/{hog[2]:.2f}, gist {gist[1]:.3f}/{gist[2]:.2f}) at {cell}; '
          f'guard {r["s8"][1]:.3f}, syn1 {r["syn1"][1]:.3f}')


others = ['corr-hog', 'corr-gist', 'corr-thumb', 'syn1', 'syn2', 'syn4']
for fam, f in (('r 1', lambda c: c.get('r', 1) == 1), ('r 2', lambda c: c.get('r', 1) == 2),
               ('r 3', lambda c: c.get('r', 1) == 3)):
    best(f'{fam} all cells', lambda c, r, p: f(c))
    best(f'{fam} guard + property', lambda c, r, p: f(c) and p and r['s8'][3])
    best(f'{fam} guard + property + other six', lambda c, r, p: f(c) and p and r['s8'][3]
         and all(r[s][3] for s in others))
