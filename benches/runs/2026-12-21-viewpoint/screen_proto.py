import numpy as np, os, sys
from PIL import Image
D='/work/shared/datasets/gardens-point'
def load(folder):
    fs=sorted(os.listdir(folder))
    return [np.asarray(Image.open(os.path.join(folder,f)).convert('RGB'),dtype=np.float64).mean(2)/255 for f in fs]
def resize_area(img,W,H):
    h,w=img.shape
    # area averaging via integral of pixel coverage
    def mat(n,N):
        M=np.zeros((N,n)); s=n/N
        for i in range(N):
            a,b=i*s,(i+1)*s
            for j in range(int(np.floor(a)),min(n,int(np.ceil(b)))):
                M[i,j]=max(0,min(b,j+1)-max(a,j))
            M[i]/=M[i].sum()
        return M
    return mat(h,H)@img@mat(w,W).T
def cells(img,W,H,cell=8,bins=9):
    im=resize_area(img,W,H)
    gx=np.zeros_like(im); gy=np.zeros_like(im)
    gx[:,1:-1]=im[:,2:]-im[:,:-2]; gx[:,0]=im[:,1]-im[:,0]; gx[:,-1]=im[:,-1]-im[:,-2]
    gy[1:-1]=im[2:]-im[:-2]; gy[0]=im[1]-im[0]; gy[-1]=im[-1]-im[-2]
    mag=np.hypot(gx,gy); th=np.degrees(np.arctan2(gy,gx))%180
    pos=th/(180/bins)-0.5; lo=np.floor(pos); fr=pos-lo; b0=(lo.astype(int))%bins; b1=(b0+1)%bins
    ncx,ncy=W//cell,H//cell
    h=np.zeros((ncy,ncx,bins))
    cy=(np.arange(ncy*cell)//cell)[:,None].repeat(ncx*cell,1); cx=(np.arange(ncx*cell)//cell)[None,:].repeat(ncy*cell,0)
    m=mag[:ncy*cell,:ncx*cell]; B0=b0[:ncy*cell,:ncx*cell]; B1=b1[:ncy*cell,:ncx*cell]; F=fr[:ncy*cell,:ncx*cell]
    np.add.at(h,(cy,cx,B0),m*(1-F)); np.add.at(h,(cy,cx,B1),m*F)
    return h
def l2hys(v,eps=1e-9,clip=0.2):
    v=v/np.sqrt((v*v).sum(-1,keepdims=True)+eps*eps); v=np.minimum(v,clip)
    return v/np.sqrt((v*v).sum(-1,keepdims=True)+eps*eps)
def blocks(h,norm='l2hys'):
    ncy,ncx,b=h.shape
    bl=np.concatenate([h[:-1,:-1],h[:-1,1:],h[1:,:-1],h[1:,1:]],-1)  # (ncy-1,ncx-1,36)
    if norm=='l2hys': bl=l2hys(bl)
    elif norm=='l2': bl=bl/np.sqrt((bl*bl).sum(-1,keepdims=True)+1e-18)
    return bl
def unit(X):
    return X/np.linalg.norm(X,axis=1,keepdims=True)
gt=np.loadtxt(os.path.join(D,'gt_pairs.csv'),delimiter=',',dtype=int)
G=np.zeros((200,200),bool); G[gt[:,0],gt[:,1]]=True
def r1(S):  # S (queries x refs) similarity; higher better
    return G[np.arange(S.shape[0]),S.argmax(1)].mean()
def lasso_scores(A,Bq,lam_rel=0.02,iters=400,blocks_of=None,positive=False):
    # A: atoms x n (unit), Bq: queries x n (unit). min lam|a|1+.5|[A I]a-b|^2 by FISTA
    At=A.T; m=A.shape[0]; n=A.shape[1]
    Dm=np.hstack([At,np.eye(n)])
    L=np.linalg.norm(Dm,2)**2
    Bt=Bq.T
    lam=lam_rel*np.maximum(np.abs(At.T@Bt).max(0),np.abs(Bt).max(0))
    x=np.zeros((m+n,Bt.shape[1])); y=x.copy(); t=1
    for _ in range(iters):
        g=Dm.T@(Dm@y-Bt)
        xn=y-g/L; xn=np.sign(xn)*np.maximum(np.abs(xn)-lam/L,0)
        tn=(1+np.sqrt(1+4*t*t))/2; y=xn+(t-1)/tn*(xn-x); x=xn; t=tn
    xa=x[:m]; e=x[m:]
    nrm=np.linalg.norm(x,axis=0); share=np.abs(e).sum(0)/np.abs(x).sum(0)
    w=(np.maximum(xa,0) if positive else np.abs(xa))/nrm
    if blocks_of is not None:
        w=np.add.reduceat(w,blocks_of,axis=0)
    return (w*(1-share)).T
import subprocess, json, tempfile
BIN='/work/wt-viewpoint/target/release/l1place'
def cli(Ar,Aq,seq='1',extra=()):
    d=tempfile.mkdtemp(dir='/tmp/vp')
    np.save(d+'/r.npy',Ar.astype(np.float64)); np.save(d+'/q.npy',Aq.astype(np.float64))
    out=subprocess.run([BIN,'match','--reference',d+'/r.npy','--query',d+'/q.npy','--gt',D+'/gt_pairs.csv','--method','both','--sequence',seq,'--json','--out',d+'/o',*extra],capture_output=True,text=True)
    if out.returncode: print(out.stderr); return None
    s=json.loads(out.stdout)
    return s['methods']['l1']['recall_at_1'],s['methods']['nn']['recall_at_1']
