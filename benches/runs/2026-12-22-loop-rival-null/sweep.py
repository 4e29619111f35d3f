import csv,json,sys
from null import load
for s in sys.argv[1:]:
    rows,P=load(s)
    ok_none=sum(1 for r in rows if r['correct']=='true' and not r['tau_limit'])
    ok=sum(1 for r in rows if r['correct']=='true')
    print(s,'P',round(P),'correct hyps',ok,'gated out',ok_none)
    for tau in [0.35,0.4,0.45,0.5,0.55,0.6,0.65]:
        acc=[r for r in rows if r['tau_limit'] and float(r['tau_limit'])>=tau]
        tp=sum(1 for r in acc if r['correct']=='true')
        print(f"  tau {tau}: acc {len(acc)} prec {tp/max(1,len(acc)):.3f} rec {tp/P:.3f}")
