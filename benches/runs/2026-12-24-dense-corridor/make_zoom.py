# A 4x denser rtabmap-corridor made by forward motion rather than a cross-fade: between frames i
# and i+1 the camera's zoom z_i (the centre crop of frame i that best correlates with frame i+1,
# searched over 1.00-1.60) is followed in four steps, frame t/4 being frame i zoomed by z_i^(t/4)
# and faded toward frame i+1 zoomed back by z_i^(t/4-1). Writes OUT/list.txt and OUT/gt.csv as
# make.py does. Needs numpy and Pillow.
import os, sys
import numpy as np
from PIL import Image

D = os.path.join(os.environ.get('L1PLACE_DATA', '/work/shared/datasets'), 'rtabmap-corridor')
OUT = sys.argv[1] if len(sys.argv) > 1 else '/tmp/dense-zoom'
os.makedirs(OUT, exist_ok=True)
F = 4
g = np.array(Image.open(f'{D}/ground_truth.bmp').convert('L')) > 0
n = g.shape[0]
ims = [Image.open(f'{D}/{i + 1}.jpg').convert('RGB') for i in range(n)]
W, H = ims[0].size


def zoom(im, z):
    """The centre crop of im of 1/z its size, resized back (z < 1: the frame shrunk, edges padded)."""
    if z >= 1:
        w, h = W / z, H / z
        box = ((W - w) / 2, (H - h) / 2, (W + w) / 2, (H + h) / 2)
        return np.asarray(im.resize((W, H), Image.BILINEAR, box=box), dtype=np.float64)
    small = im.resize((max(1, round(W * z)), max(1, round(H * z))), Image.BILINEAR)
    canvas = Image.new('RGB', (W, H))
    canvas.paste(small, ((W - small.size[0]) // 2, (H - small.size[1]) // 2))
    return np.asarray(canvas, dtype=np.float64)


def grey(a):
    x = a.mean(axis=2)
    return (x - x.mean()) / (x.std() + 1e-9)


def best_zoom(a, b):
    target = grey(np.asarray(b, dtype=np.float64))
    zs = np.linspace(1.0, 1.6, 25)
    return max(zs, key=lambda z: float((grey(zoom(a, z)) * target).mean()))


paths, orig = [], []
for i in range(n):
    z = best_zoom(ims[i], ims[i + 1]) if i < n - 1 else 1.0
    for t in range(F if i < n - 1 else 1):
        a = t / F
        im = zoom(ims[i], z ** a)
        if a > 0:
            im = (1 - a) * im + a * zoom(ims[i + 1], z ** (a - 1))
        p = f'{OUT}/f{len(paths):04d}.png'
        Image.fromarray(np.clip(im + 0.5, 0, 255).astype(np.uint8)).save(p)
        paths.append(p)
        orig.append(i + (1 if a > 0.5 else 0))
open(f'{OUT}/list.txt', 'w').write('\n'.join(paths) + '\n')
with open(f'{OUT}/gt.csv', 'w') as f:
    for a in range(len(paths)):
        for b in range(a):
            if g[orig[a], orig[b]] or g[orig[b], orig[a]]:
                f.write(f'{a},{b}\n')
print(len(paths), 'frames')
