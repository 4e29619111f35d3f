"""Per family, the best smallest gardens-point-loop ratio (both at precision >= 0.9) over the cells
that hold the guard world and the property and every other set but the one named (or none)."""
import simulate as S
S.RECORDS = {s: S.load(s) for s in S.SETS + ['propK5', 'propK5L10']}
rows = []
for cell in list(S.cells()) + list(S.cells_f()):
    met, margin, res, pr = S.evaluate(cell)
    rows.append((cell, res, pr))
others = [s for s in S.SETS if not s.startswith('gpl') and s != 's8']
print(f"{'family':6} {'all six held':>12} " + ' '.join(f'{"but " + s:>14}' for s in others))
for fam in S.FAMILY_ORDER:
    line = []
    for skip in [None] + others:
        best = 0.0
        for cell, res, pr in rows:
            if cell['family'] != fam or not res['s8'][3] or pr[0] or not pr[1]:
                continue
            if not all(res[s][3] for s in others if s != skip):
                continue
            if res['gpl-hog'][1] >= 0.9 and res['gpl-gist'][1] >= 0.9:
                best = max(best, min(res['gpl-hog'][2], res['gpl-gist'][2]))
        line.append(best)
    print(f'{fam:6} {line[0]:12.2f} ' + ' '.join(f'{v:14.2f}' for v in line[1:]))
