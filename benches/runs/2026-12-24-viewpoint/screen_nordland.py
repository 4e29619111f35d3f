# Region nn matcher on Nordland's first 600 frames (summer reference, winter query, aligned:2).
from screen_regions import *
import sys
N0 = '/work/shared/datasets/nordland'
def load_list(season):
    fs = sorted(os.listdir(f'{N0}/{season}'))[:600]
    return [np.asarray(Image.open(f'{N0}/{season}/{f}').convert('RGB'), dtype=np.float64).mean(2) / 255 for f in fs]
Rn = load_list('summer'); Qn = load_list('winter')
Gn = np.abs(np.arange(600)[:, None] - np.arange(600)[None]) <= 2
def r1n(S): return Gn[np.arange(S.shape[0]), S.argmax(1)].mean()
for W, H, windows in [(64, 48, [(0, 0), (2, 0), (2, 1)]), (160, 88, [(0, 0), (6, 1)])]:
    qr = np.stack([regions(i, W, H) for i in Qn]); rr = np.stack([regions(i, W, H) for i in Rn])
    out = [f'nordland-600 hog{W}x{H}']
    for dx, dy in windows:
        S = np.concatenate([sim_window(qr[i:i + 100], rr, dx, dy) for i in range(0, 600, 100)])
        out.append(f'w({dx},{dy}) {r1n(S):.3f}')
    print('  '.join(out), flush=True)
