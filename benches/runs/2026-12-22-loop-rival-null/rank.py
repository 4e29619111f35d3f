import sys
from null import load, sets
def best90(items,P):
    items=sorted(items,key=lambda x:-x[0]); tp=0;b=0;thr=None
    for n,(s,c) in enumerate(items,1):
        tp+=c
        if tp/n>=0.9 and tp/P>b: b=tp/P; thr=s
    return b,thr
print(f"{'set':10} score  tau_limit  score|gated  ratio·rival")
for s in sets:
    rows,P=load(s)
    h=[r for r in rows if r['hypothesis']]
    c=lambda r: r['correct']=='true'
    a=best90([(float(r['score']),c(r)) for r in h],P)
    b=best90([(float(r['tau_limit']),c(r)) for r in h if r['tau_limit']],P)
    d=best90([(float(r['score']),c(r)) for r in h if r['tau_limit']],P)
    print(f"{s:10} {a[0]:.3f}  {b[0]:.3f}@{b[1]}  {d[0]:.3f}")
