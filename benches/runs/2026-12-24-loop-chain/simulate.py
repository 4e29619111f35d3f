import csv,sys,json,math
sets=sys.argv[1].split(',')
DELTA=float(sys.argv[2]); C=float(sys.argv[3]); TAU=0.6
def load(s):
    rows=[r for r in csv.DictReader(open(f'/tmp/h_{s}/detections.csv')) if r['method']=='l1']
    sm=json.load(open(f'/tmp/h_{s}/summary.json'))['methods']['methods']['l1']
    pos=round(sm['accepted']*sm['precision']/sm['recall']) if sm['recall']>0 else None
    return rows,pos,sm
def simulate(rows):
    chain=[]; prev=None; sgn=0; out=[]
    for r in rows:
        h=int(r['hypothesis']) if r['hypothesis'] else None
        t=float(r['tau_limit']) if r['tau_limit'] else None
        d=None if (h is None or prev is None) else h-prev
        ok = t is not None and d is not None and abs(d)<=3 and (d==0 or sgn==0 or sgn==((d>0)-(d<0)))
        if ok:
            if d!=0 and sgn==0: sgn=(d>0)-(d<0)
            chain.append(t)
        else:
            chain=[t] if t is not None else []; sgn=0
        prev=h
        rp=int(r['recent_past']) if r['recent_past'] else 10
        R=math.ceil(C*rp/10)
        new=t
        if t is not None and len(chain)>=R+1:
            new=max(t, min(chain[-(R+1):])+DELTA)
        out.append((new, r['correct']=='true'))
    return out
def pr(out,pos):
    acc=[o for o in out if o[0] is not None and o[0]>=TAU]
    tp=sum(o[1] for o in acc); P=tp/len(acc) if acc else 0; Rc=tp/pos
    srt=sorted([o for o in out if o[0] is not None],key=lambda o:-o[0])
    best=0; tp2=0
    for k,o in enumerate(srt):
        tp2+=o[1]
        if tp2/(k+1)>=0.9: best=max(best,tp2/pos)
    return len(acc),P,Rc,best
for s in sets:
    rows,pos,sm=load(s)
    a0,P0,R0,b0=pr([(float(r['tau_limit']) if r['tau_limit'] else None, r['correct']=='true') for r in rows],pos)
    a,P,Rc,b=pr(simulate(rows),pos); b=b0=sm['best_recall_at_precision_90']
    f=lambda P,R,b: ('*' if P>=0.9 and b>0 and R/b>=0.7 else ' ')
    print(f"{s:10} old acc {a0:3d} P {P0:.3f} R {R0:.3f} best {b0:.3f} ratio {R0/b0 if b0 else 0:.2f}{f(P0,R0,b0)} | new acc {a:3d} P {P:.3f} R {Rc:.3f} best {b:.3f} ratio {Rc/b if b else 0:.2f}{f(P,Rc,b)}")
