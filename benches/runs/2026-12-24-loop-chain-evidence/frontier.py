"""Per family: the best smallest gardens-point-loop ratio over all cells, over those that hold
the guard world and the property, and over those that also hold the other six sets."""
import simulate

simulate.RECORDS = {s: simulate.load(s) for s in simulate.SETS + ['propK5', 'propK5L10']}
OTHERS = ['corr-hog', 'corr-gist', 'corr-thumb', 'syn1', 'syn2', 'syn4']
for family in ('m1', 'm2', 'n', 'm1p', 'm2p'):
    best = {'all': (0, None), 'guard': (0, None), 'six': (0, None)}
    for cell in (c for c in list(simulate.cells()) + list(simulate.cells(True)) if c['family'] == family):
        met, margin, result, (bad, gained) = simulate.evaluate(cell)
        gpl = min(result['gpl-hog'][2], result['gpl-gist'][2])
        guard = result['s8'][1] >= 0.8 and bad == 0 and gained > 0
        six = guard and all(result[s][3] for s in OTHERS)
        line = simulate.text(result, (bad, gained))
        for key, ok in (('all', True), ('guard', guard), ('six', six)):
            if ok and gpl > best[key][0]:
                best[key] = (gpl, (cell, line))
    for key, (gpl, what) in best.items():
        print(f'{family} {key:5} best smallest gpl ratio {gpl:.2f}', what[0] if what else '')
        if what:
            print('   ', what[1])
