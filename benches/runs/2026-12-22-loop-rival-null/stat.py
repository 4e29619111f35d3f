from null import load, sets
def curve(items,P):
    items=sorted(items,key=lambda x:-x[0]); tp=0;b=0;thr=None
    for n,(s,c) in enumerate(items,1):
        tp+=c
        if tp/n>=0.9 and tp/P>b: b=tp/P; thr=s
    return b,thr
def at(items,P,thr):
    acc=[c for s,c in items if s>=thr]; tp=sum(acc)
    return (tp/len(acc) if acc else 1.0), tp/P
stats={
 't':lambda t,r:t,
 't-r':lambda t,r:t-r,
 '1-r/t':lambda t,r:1-r/t if t>0 else -1,
 't*(1-r/t)^.5':lambda t,r:t*max(0,1-r/t)**.5,
 't-0.5r':lambda t,r:t-0.5*r,
}
data={}
for s in sets:
    rows,P=load(s)
    bestscore=curve([(float(r['score']),r['correct']=='true') for r in rows if r['hypothesis']],P)[0]
    data[s]=(rows,P,bestscore)
for name,f in stats.items():
    per={}
    for s,(rows,P,bs) in data.items():
        items=[(f(float(r['tau_limit']),float(r['rival_limit'] or 0)),r['correct']=='true') for r in rows if r['tau_limit']]
        per[s]=(items,P,bs,curve(items,P))
    thr=[v[3][1] for v in per.values() if v[3][1] is not None]
    common=max(thr)
    line=f"{name:14} thr90 " + " ".join(f"{v[3][1]:.2f}" if v[3][1] is not None else " -- " for v in per.values())
    res=[]
    for s,(items,P,bs,_) in per.items():
        p,rc=at(items,P,common); res.append(f"{p:.2f}/{rc/bs:.2f}")
    print(line, f"| common {common:.2f}:", " ".join(res))
print("sets:"," ".join(sets))
