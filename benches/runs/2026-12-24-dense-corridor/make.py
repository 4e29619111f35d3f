# A 4x denser rtabmap-corridor: three cross-faded frames between each pair of consecutive frames
# (333 frames), written to OUT (default /tmp/dense) with list.txt and gt.csv (frame a revisits b
# when the nearest original frames are a loop in ground_truth.bmp). Needs numpy and Pillow.
import os, sys
import numpy as np
from PIL import Image
D=os.path.join(os.environ.get('L1PLACE_DATA','/work/shared/datasets'),'rtabmap-corridor')
OUT=sys.argv[1] if len(sys.argv)>1 else '/tmp/dense'
os.makedirs(OUT,exist_ok=True)
g=np.array(Image.open(f'{D}/ground_truth.bmp').convert('L'))>0
n=g.shape[0]
ims=[np.asarray(Image.open(f'{D}/{i+1}.jpg').convert('RGB'),dtype=np.float64) for i in range(n)]
F=4
paths=[]; orig=[]
for i in range(n):
    for t in range(F if i<n-1 else 1):
        a=t/F
        im=(1-a)*ims[i]+a*(ims[i+1] if i<n-1 else ims[i])
        p=f'{OUT}/f{len(paths):04d}.png'
        Image.fromarray(np.clip(im+0.5,0,255).astype(np.uint8)).save(p)
        paths.append(p); orig.append(i + (1 if a>0.5 else 0))
open(f'{OUT}/list.txt','w').write('\n'.join(paths)+'\n')
with open(f'{OUT}/gt.csv','w') as f:
    for a in range(len(paths)):
        for b in range(a):
            if g[orig[a],orig[b]] or g[orig[b],orig[a]]:
                f.write(f'{a},{b}\n')
print(len(paths), 'frames', sum(1 for _ in open(f'{OUT}/gt.csv')), 'pairs', g.sum(), 'orig pairs')
