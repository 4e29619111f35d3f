import subprocess, json, csv, sys, os
B=os.environ.get('L1PLACE_BIN','/work/wt-chain/target/release/l1place'); D='/work/shared/datasets'
sets={
 'corr-hog':[f'{D}/rtabmap-corridor','--gt',f'{D}/rtabmap-corridor/ground_truth.bmp','--descriptor','hog:64x48'],
 'corr-gist':[f'{D}/rtabmap-corridor','--gt',f'{D}/rtabmap-corridor/ground_truth.bmp','--descriptor','gist'],
 'corr-thumb':[f'{D}/rtabmap-corridor','--gt',f'{D}/rtabmap-corridor/ground_truth.bmp','--descriptor','thumb:8x6'],
 'gpl-hog':[f'{D}/gardens-point-loop/frames','--gt',f'{D}/gardens-point-loop/gt_pairs.csv','--descriptor','hog:64x48'],
 'gpl-gist':[f'{D}/gardens-point-loop/frames','--gt',f'{D}/gardens-point-loop/gt_pairs.csv','--descriptor','gist'],
 'syn1':['synthetic','--density','1'],'syn2':['synthetic','--density','2'],'syn4':['synthetic','--density','4'],
}
extra=sys.argv[1:]
only=os.environ.get('SETS')
print(f"{'set':11} {'acc':>4} {'prec':>5} {'rec':>5} {'best@.9':>7} {'ratio':>5} {'AP':>5} {'nnAP':>5} {'R@1':>5} {'nnR1':>5} minFPgap")
for name,args in sets.items():
    if only and name not in only.split(','): continue

    out=os.environ.get('OUT','/tmp/cl')+f'_{name}'
    r=subprocess.run([B,'loops',*args,'--method','both','--out',out,'--json',*extra],capture_output=True,text=True)
    if r.returncode: print(name, r.stderr.strip()[:300]); continue
    s=json.loads(r.stdout); l=s['methods']['l1']; n=s['methods']['nn']
    best=l['best_recall_at_precision_90']; tau90=l.get('tau_at_precision_90')
    gaps=[int(row['frame'])-int(row['hypothesis']) for row in csv.DictReader(open(f'{out}/detections.csv')) if row['method']=='l1' and row['accepted']=='true' and row['correct']!='true']
    ratio=l['recall']/best if best>0 else 0
    print(f"{name:11} {l['accepted']:4d} {l['precision']:5.3f} {l['recall']:5.3f} {best:7.3f} {ratio:5.2f} {l['average_precision']:5.3f} {n['average_precision']:5.3f} {l['recall_at_1']:5.3f} {n['recall_at_1']:5.3f} {min(gaps) if gaps else '-'} nFP={len(gaps)} tau90={tau90}")
