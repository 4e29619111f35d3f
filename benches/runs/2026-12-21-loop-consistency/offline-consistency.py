import csv, json, sys, os
# offline temporal-consistency filter over the harness outputs
sets=['corr-hog','corr-gist','corr-thumb','gpl-hog','gpl-gist','syn1','syn2','syn4']
slack=int(os.environ.get('SLACK','2'))
k=int(os.environ.get('K','2'))
tot=[]
for name in sets:
    d=f'/tmp/h_{name}'
    if not os.path.exists(d+'/detections.csv'): continue
    s=json.load(open(d+'/summary.json')); l=s['methods']['l1']
    rows=[r for r in csv.DictReader(open(d+'/detections.csv')) if r['method']=='l1']
    tp=sum(1 for r in rows if r['accepted']=='true' and r['correct']=='true')
    pos=round(tp/l['recall']) if l['recall']>0 else None
    if pos is None:
        pos=s['methods']['l1'].get('frames_with_loop')
    hyp={int(r['frame']):(int(r['hypothesis']) if r['hypothesis'] else None) for r in rows}
    best=0
    for row in csv.DictReader(open(f'{d}/pr.csv')):
        if row['method']=='l1' and float(row['precision'])>=0.9: best=max(best,float(row['recall']))
    def consistent(f):
        h=hyp.get(f)
        if h is None: return False
        for i in range(1,k):
            p=hyp.get(f-i)
            if p is None: return False
            if not (abs(h-i-p)<=slack*i or abs(h+i-p)<=slack*i): return False
        return True
    acc=[r for r in rows if r['accepted']=='true' and consistent(int(r['frame']))]
    tp2=sum(1 for r in acc if r['correct']=='true')
    prec=tp2/len(acc) if acc else 0; rec=tp2/pos if pos else 0
    print(f"{name:11} acc {len(acc):4d} prec {prec:5.3f} rec {rec:5.3f} best {best:5.3f} ratio {rec/best if best else 0:4.2f}   (was acc {l['accepted']} prec {l['precision']:.3f} rec {l['recall']:.3f})")
