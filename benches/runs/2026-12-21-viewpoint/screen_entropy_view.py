from t4 import *
from skimage.filters.rank import entropy
from skimage.morphology import disk
f=lambda i: blocks(cells(i,64,48))
A=[];own=[]
for p,im in enumerate(R):
    for c in crops(im,5,3,0.8): A.append(f(c).ravel()); own.append(p)
A=unit(np.array(A)); own=np.array(own)
def score(B):
    S=unit(np.array(B))@A.T; P=np.full((200,200),-9.)
    for p in range(200): P[:,p]=S[:,own==p].max(1)
    return r1(P)
Bc=[];Be=[];Bl=[]
for im in Q:
    cs=crops(im,5,3,0.8)
    ent=[entropy((c*255).astype(np.uint8),disk(3)).mean() for c in cs]
    Bc.append(f(cs[7]).ravel()); Be.append(f(cs[int(np.argmax(ent))]).ravel()); Bl.append(f(cs[int(np.argmin(ent))]).ravel())
print('centre',score(Bc),'max-entropy crop',score(Be),'min-entropy crop',score(Bl))
