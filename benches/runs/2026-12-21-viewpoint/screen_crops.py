from proto import *
Q=load(D+'/query'); R=load(D+'/reference')
def crops(img,C,Rw,s):
    h,w=img.shape; cw,ch=max(2,round(w*s)),max(2,round(h*s))
    off=lambda k,n,room: room//2 if n==1 else (k*room+(n-1)//2)//(n-1)
    return [img[off(r,Rw,h-ch):off(r,Rw,h-ch)+ch, off(c,C,w-cw):off(c,C,w-cw)+cw] for r in range(Rw) for c in range(C)]
def d(img,f=lambda i: blocks(cells(i,64,48))): return f(img).ravel()
def run(refspec,qspec,f=lambda i: blocks(cells(i,64,48)),name=''):
    A=[];own=[]
    for p,im in enumerate(R):
        for c in crops(im,*refspec): A.append(d(c,f)); own.append(p)
    A=unit(np.array(A)); own=np.array(own)
    B=[]
    for im in Q:
        cs=crops(im,*qspec); B.append(np.mean([unit(d(c,f)[None])[0] for c in cs],0) if False else d(cs[0],f))
    B=unit(np.array(B))
    S=B@A.T; P=np.full((200,200),-9.)
    for p in range(200): P[:,p]=S[:,own==p].max(1)
    print(f'{name} ref {refspec} q {qspec}: nn-blockmax R@1 {r1(P):.3f}',flush=True)
run((1,1,1.0),(1,1,1.0))
run((5,3,0.8),(1,1,1.0))
run((5,3,0.8),(1,1,0.8))
run((5,1,0.8),(1,1,0.8))
run((7,3,0.8),(1,1,0.8))
run((5,3,0.7),(1,1,0.7))
run((5,3,0.9),(1,1,0.9))
run((9,3,0.6),(1,1,0.6))
