from proto import *
from skimage.feature import hog as skhog
from skimage.filters.rank import entropy
from skimage.morphology import disk
from PIL import Image
import sys
Q=load(D+'/query'); R=load(D+'/reference')
S=int(sys.argv[1]); cell=int(sys.argv[2]); ET=float(sys.argv[3])
def up(img): return np.array(Image.fromarray((img*255).astype(np.uint8)).resize((S,S),Image.BILINEAR))
def regions(img):
    u=up(img)
    h=skhog(u,orientations=8,pixels_per_cell=(cell,cell),cells_per_block=(2,2),block_norm='L2',feature_vector=False)
    n=S//cell-1; h=h.reshape(n*n,-1)
    h=h/np.maximum(np.linalg.norm(h,axis=1,keepdims=True),1e-12)
    ent=entropy(u,disk(5)).astype(float)
    g=np.array([[ent[i*cell:i*cell+2*cell,j*cell:j*cell+2*cell].mean() for j in range(n)] for i in range(n)]).ravel()
    g=g/g.max()
    return h,g
qr=[regions(i) for i in Q]; rr=[regions(i) for i in R]
Rall=np.stack([h for h,_ in rr])  # refs x regions x d
Sim=np.zeros((200,200))
for qi,(h,g) in enumerate(qr):
    sel=g>=ET; hq=h[sel]; w=g[sel]
    dots=np.einsum('qd,rkd->rqk',hq,Rall).max(2)  # refs x selq
    Sim[qi]=(dots*w).sum(1)/w.sum()
print(S,cell,ET,'cohog-like R@1',r1(Sim))
np.save(f'/tmp/vp/cohog_{S}_{cell}.npy',Sim)
