import subprocess, json, csv, sys, os
B=os.environ.get('B','/work/main/target/release/l1place')
T=os.environ.get('LISTS', os.path.dirname(os.path.abspath(__file__)))
sets={
 'gprev-hog':[f'{T}/gp-rev.txt','--gt','aligned:2','--descriptor','hog:64x48'],
 'gprev-gist':[f'{T}/gp-rev.txt','--gt','aligned:2','--descriptor','gist'],
 'nordB-hog':[f'{T}/nord-b.txt','--gt','aligned:2','--descriptor','hog:64x48'],
 'nordfast-hog':[f'{T}/nord-fast.txt','--gt','aligned:2','--descriptor','hog:64x48'],
 'nordws-gist':[f'{T}/nord-ws.txt','--gt','aligned:2','--descriptor','gist'],
}
only=os.environ.get('SETS')
print(f"{'set':13} {'acc':>4} {'prec':>5} {'rec':>5} {'best@.9':>7} {'ratio':>5} {'AP':>5} {'nnAP':>5} {'R@1':>5} {'nnR1':>5}")
for name,args in sets.items():
    if only and name not in only.split(','): continue
    out=f'/tmp/unseen_{name}'
    r=subprocess.run([B,'loops',*args,'--method','both','--out',out,'--json',*sys.argv[1:]],capture_output=True,text=True)
    if r.returncode: print(name, r.stderr.strip()[:300]); continue
    s=json.loads(r.stdout); l=s['methods']['l1']; n=s['methods']['nn']
    best=l['best_recall_at_precision_90']
    ratio=l['recall']/best if best>0 else 0
    print(f"{name:13} {l['accepted']:4d} {l['precision']:5.3f} {l['recall']:5.3f} {best:7.3f} {ratio:5.2f} {l['average_precision']:5.3f} {n['average_precision']:5.3f} {l['recall_at_1']:5.3f} {n['recall_at_1']:5.3f}", flush=True)
