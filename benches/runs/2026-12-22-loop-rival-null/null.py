import csv,json,sys,math
sets=['corr-hog','corr-gist','corr-thumb','gpl-hog','gpl-gist','syn1','syn2','syn4','nord']
def q(v,p):
    v=sorted(v); return v[min(len(v)-1,int(p*(len(v))))] if v else float('nan')
def load(s):
    rows=[r for r in csv.DictReader(open(f'/tmp/h_{s}/detections.csv')) if r['method']=='l1']
    sm=json.load(open(f'/tmp/h_{s}/summary.json')); l=sm['methods']['l1']
    tp=sum(1 for r in rows if r['accepted']=='true' and r['correct']=='true')
    P=tp/l['recall'] if l['recall']>0 else None
    return rows,P
if __name__=="__main__":
 for s in sets:
     rows,P=load(s)
     riv=[float(r['rival_limit']) for r in rows if r['rival_limit']]
     bad=[float(r['tau_limit']) for r in rows if r['tau_limit'] and r['correct']!='true']
     print(f"{s:10} rival n={len(riv)} q50={q(riv,.5):.3f} q90={q(riv,.9):.3f} q95={q(riv,.95):.3f} q99={q(riv,.99):.3f} max={max(riv):.3f} | bad q90={q(bad,.9):.3f} q99={q(bad,.99):.3f} max={max(bad) if bad else 0:.3f}")
