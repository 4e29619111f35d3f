from screen_regions import *
import sys
for W, H in [(128, 72), (160, 88), (192, 112)]:
    qr = np.stack([regions(i, W, H) for i in Q]); rr = np.stack([regions(i, W, H) for i in R])
    line = [f'hog{W}x{H} blocks {qr.shape[1]}x{qr.shape[2]}']
    for dx, dy in [(4, 1), (5, 1), (6, 1), (4, 2), (6, 2), (8, 2)]:
        t = time.time()
        line.append(f'w({dx},{dy}) {r1(sim_window(qr, rr, dx, dy)):.3f}')
    print('  '.join(line), f'{time.time()-t:.0f}s', flush=True)
