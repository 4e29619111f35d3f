# l1 over per-query deformed references: for query q and reference r, r~ = each of r's regions
# at its best offset (within the window) for q's region there; cos(q, r~) is the region nn
# similarity. l1: q solved over [r~_1 .. r~_K I] for nn's top K, evidence = positive coefs.
from screen_regions import *
import sys
W, H, dx, dy, K = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5])
lams = [float(v) for v in sys.argv[6].split(',')]
qr = np.stack([regions(i, W, H) for i in Q]); rr = np.stack([regions(i, W, H) for i in R])
N, by, bx, d = qr.shape
def deformed(qi, refs):
    # (len(refs), by, bx, d): each ref region at its best offset for query qi's region
    q = qr[qi]; best = np.full((len(refs), by, bx), -np.inf); arg = np.zeros((len(refs), by, bx, d))
    for oy in range(-dy, dy + 1):
        for ox in range(-dx, dx + 1):
            ys = slice(max(0, -oy), min(by, by - oy)); xs = slice(max(0, -ox), min(bx, bx - ox))
            yr = slice(max(0, oy), min(by, by + oy)); xr = slice(max(0, ox), min(bx, bx + ox))
            cand = rr[refs][:, yr, xr]
            dots = (cand * q[ys, xs][None]).sum(-1)
            upd = dots > best[:, ys, xs]
            b = best[:, ys, xs]; b[upd] = dots[upd]; best[:, ys, xs] = b
            a = arg[:, ys, xs]; a[upd] = cand[upd]; arg[:, ys, xs] = a
    return arg, best
def lasso(A, b, lam_rel, iters=300):
    # A: n x m unit columns, b unit; min lam|[x e]|_1 + .5|Ax+e-b|^2, FISTA
    n, m = A.shape
    lam = lam_rel * max(np.abs(A.T @ b).max(), np.abs(b).max())
    L = (np.linalg.norm(A, 2) + 1) ** 2
    x = np.zeros(m + n); y = x.copy(); t = 1.0
    for _ in range(iters):
        r = A @ y[:m] + y[m:] - b
        g = np.concatenate([A.T @ r, r])
        xn = y - g / L; xn = np.sign(xn) * np.maximum(np.abs(xn) - lam / L, 0)
        tn = (1 + np.sqrt(1 + 4 * t * t)) / 2; y = xn + (t - 1) / tn * (xn - x); x = xn; t = tn
    return x[:m], x[m:]
S = sim_window(qr, rr, dx, dy)
print(f'hog{W}x{H} w({dx},{dy}) nn {r1(S):.3f}', flush=True)
for lam in lams:
    L1 = np.zeros_like(S) - 1
    for qi in range(N):
        top = np.argsort(-S[qi])[:K]
        arg, _ = deformed(qi, top)
        A = arg.reshape(K, -1).T; A = A / np.linalg.norm(A, axis=0)
        b = qr[qi].ravel(); b = b / np.linalg.norm(b)
        x, e = lasso(A, b, lam)
        L1[qi, top] = np.maximum(x, 0) + 1e-9 * S[qi, top]
    print(f'  K={K} lambda={lam} l1 {r1(L1):.3f}', flush=True)
