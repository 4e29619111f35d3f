# Region matching screen on gardens-point (nn similarity only): regions = HOG 2x2-cell blocks.
from proto import *
import itertools, time
Q = load(D + '/query'); R = load(D + '/reference')

def regions(img, W, H, norm='l2hys'):
    return blocks(cells(img, W, H), norm)  # (by, bx, 36)

def sim_window(qr, rr, dx, dy, weight=None):
    # qr: (N, by, bx, d), rr: (M, by, bx, d); mean over query regions of best ref region within window
    N, by, bx, d = qr.shape
    M = rr.shape[0]
    best = np.full((N, M, by, bx), -np.inf)
    for oy in range(-dy, dy + 1):
        for ox in range(-dx, dx + 1):
            # query region (y, x) vs ref region (y+oy, x+ox)
            ys = slice(max(0, -oy), min(by, by - oy)); xs = slice(max(0, -ox), min(bx, bx - ox))
            yr = slice(max(0, oy), min(by, by + oy)); xr = slice(max(0, ox), min(bx, bx + ox))
            a = qr[:, ys, xs].reshape(N, -1, d); b = rr[:, yr, xr].reshape(M, -1, d)
            dots = np.matmul(a.transpose(1, 0, 2), b.transpose(1, 2, 0)).transpose(1, 2, 0).reshape(N, M, ys.stop - ys.start, xs.stop - xs.start)
            sub = best[:, :, ys, xs]
            np.maximum(sub, dots, out=sub)
            best[:, :, ys, xs] = sub
    best[np.isinf(best)] = 0
    if weight is None:
        return best.mean((2, 3))
    w = weight[:, None]  # (N,1,by,bx)
    return (best * w).sum((2, 3)) / w.sum((2, 3))

def sim_all(qr, rr):
    N, by, bx, d = qr.shape; M = rr.shape[0]
    a = qr.reshape(N, -1, d); b = rr.reshape(M, -1, d)
    out = np.zeros((N, M))
    for i in range(N):
        out[i] = np.einsum('pd,mkd->mpk', a[i], b).max(2).mean(1)
    return out

if __name__ == '__main__':
    for W, H in [(64, 48), (96, 56), (128, 72)]:
        qr = np.stack([regions(i, W, H) for i in Q]); rr = np.stack([regions(i, W, H) for i in R])
        hol = r1(unit(qr.reshape(200, -1)) @ unit(rr.reshape(200, -1)).T)
        line = [f'hog{W}x{H} blocks {qr.shape[1]}x{qr.shape[2]} holistic {hol:.3f}']
        for dx, dy in [(0, 0), (1, 0), (2, 0), (1, 1), (2, 1), (3, 1), (4, 1), (3, 2)]:
            if dx >= qr.shape[2] or dy >= qr.shape[1]: continue
            line.append(f'w({dx},{dy}) {r1(sim_window(qr, rr, dx, dy)):.3f}')
        line.append(f'all {r1(sim_all(qr, rr)):.3f}')
        print('  '.join(line), flush=True)
