# l1 per query region: each query region (36 values) solved over [A_p I], A_p = the regions of
# nn's top-K references within the window of its position; evidence of a place = sum over the
# query's regions of its positive coefficients (scaled by 1/|x|_2 and (1 - share), as match).
from screen_regions import *
import sys
W, H, dx, dy, K = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5])
lams = [float(v) for v in sys.argv[6].split(',')]
qr = np.stack([regions(i, W, H) for i in Q]); rr = np.stack([regions(i, W, H) for i in R])
N, by, bx, d = qr.shape
offs = [(oy, ox) for oy in range(-dy, dy + 1) for ox in range(-dx, dx + 1)]
def dictionaries(refs):
    # (by*bx, d, K*len(offs)) dictionary per region position; zero columns outside the grid
    Dm = np.zeros((by, bx, d, len(refs), len(offs)))
    for k, (oy, ox) in enumerate(offs):
        ys = slice(max(0, -oy), min(by, by - oy)); xs = slice(max(0, -ox), min(bx, bx - ox))
        yr = slice(max(0, oy), min(by, by + oy)); xr = slice(max(0, ox), min(bx, bx + ox))
        Dm[ys, xs, :, :, k] = rr[refs][:, yr, xr].transpose(1, 2, 3, 0)
    return Dm.reshape(by * bx, d, len(refs) * len(offs))
def lasso_batch(A, B, lam_rel, iters=150):
    # A: (P, d, m), B: (P, d); min lam|[x e]|_1 + .5|Ax+e-b|^2 per P, FISTA
    P, n, m = A.shape
    At = A.transpose(0, 2, 1)
    lam = lam_rel * np.maximum(np.abs(np.einsum('pmd,pd->pm', At, B)).max(1), np.abs(B).max(1))[:, None]
    L = np.array([(np.linalg.norm(a, 2) + 1) ** 2 for a in A])[:, None]
    x = np.zeros((P, m + n)); y = x.copy(); t = 1.0
    for _ in range(iters):
        r = np.einsum('pdm,pm->pd', A, y[:, :m]) + y[:, m:] - B
        g = np.concatenate([np.einsum('pmd,pd->pm', At, r), r], 1)
        xn = y - g / L; xn = np.sign(xn) * np.maximum(np.abs(xn) - lam / L, 0)
        tn = (1 + np.sqrt(1 + 4 * t * t)) / 2; y = xn + (t - 1) / tn * (xn - x); x = xn; t = tn
    return x[:, :m], x[:, m:]
S = sim_window(qr, rr, dx, dy)
print(f'hog{W}x{H} w({dx},{dy}) nn {r1(S):.3f}', flush=True)
res = {lam: np.zeros_like(S) - 1 for lam in lams}
t0 = time.time()
STEP = int(sys.argv[7]) if len(sys.argv) > 7 else 1
sub = np.arange(0, N, STEP)
print(f'  nn on queries 0::{STEP}: {G[sub, S[sub].argmax(1)].mean():.3f}', flush=True)
for qi in sub:
    top = np.argsort(-S[qi])[:K]
    A = dictionaries(top)
    B = qr[qi].reshape(by * bx, d)
    for lam in lams:
        x, e = lasso_batch(A, B, lam)
        nrm = np.sqrt((x * x).sum(1) + (e * e).sum(1))[:, None] + 1e-18
        share = np.abs(e).sum(1) / (np.abs(x).sum(1) + np.abs(e).sum(1) + 1e-18)
        w = np.maximum(x, 0) / nrm * (1 - share)[:, None]
        ev = w.reshape(-1, K, len(offs)).sum((0, 2))
        res[lam][qi, top] = ev + 1e-9 * S[qi, top]
    if qi == 9 * STEP: print(f'  10 queries in {time.time()-t0:.0f}s', flush=True)
for lam in lams:
    print(f'  K={K} lambda={lam} region-l1 on 0::{STEP} {G[sub, res[lam][sub].argmax(1)].mean():.3f}', flush=True)
