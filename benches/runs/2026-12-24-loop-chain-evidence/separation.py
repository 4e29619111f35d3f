"""How well each frame's evidence separates true from false hypotheses, per set: among frames
with a tau limit (passed every test but tau), the AUC of the limit, of the margin ratio S / R,
and of the ratio among the frames the defaults refuse (limit < tau after today's chain); and
the margin ratio's quartiles for true and false frames."""
import simulate


def auc(pos, neg):
    if not pos or not neg:
        return float('nan')
    wins = sum((p > n) + 0.5 * (p == n) for p in pos for n in neg)
    return wins / (len(pos) * len(neg))


def quartiles(v):
    v = sorted(min(x, 99.0) for x in v)
    return '/'.join(f'{v[int(q * (len(v) - 1))]:.2f}' for q in (0.25, 0.5, 0.75)) if v else '-'


def main():
    print('set        n_true n_false  AUC(limit) AUC(S/R) AUC(S/R|refused)  S/R true q1/q2/q3  false q1/q2/q3')
    for s in simulate.SETS:
        records, _ = simulate.load(s)
        out = simulate.simulate(records)
        with_limit = [(r, o) for r, o in zip(records, out) if r[1] is not None]
        true = [(r, o) for r, o in with_limit if r[3]]
        false = [(r, o) for r, o in with_limit if not r[3]]
        refused_t = [r[5] for r, o in true if o < simulate.TAU]
        refused_f = [r[5] for r, o in false if o < simulate.TAU]
        print(f'{s:10} {len(true):6} {len(false):7}  {auc([r[1] for r, _ in true], [r[1] for r, _ in false]):10.3f}'
              f' {auc([r[5] for r, _ in true], [r[5] for r, _ in false]):8.3f} {auc(refused_t, refused_f):16.3f}'
              f'  {quartiles([r[5] for r, _ in true]):>18} {quartiles([r[5] for r, _ in false]):>15}')


if __name__ == '__main__':
    main()
