from screen_regions import *
for W, H, windows in [(160, 88, [(7, 1), (8, 1)]), (192, 112, [(6, 1), (8, 1), (8, 2)])]:
    qr = np.stack([regions(i, W, H) for i in Q]); rr = np.stack([regions(i, W, H) for i in R])
    line = [f'hog{W}x{H} blocks {qr.shape[1]}x{qr.shape[2]}']
    for dx, dy in windows:
        line.append(f'w({dx},{dy}) {r1(sim_window(qr, rr, dx, dy)):.3f}')
        print('  '.join(line), flush=True)
