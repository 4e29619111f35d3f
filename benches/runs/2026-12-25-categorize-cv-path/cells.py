import json,sys
rows=[]
for f in sys.argv[1:]:
    s=json.load(open(f))
    p=s['pca_selection']
    cells=[(k,tuple(b['mean_class_accuracy']),tuple(b['no_decision_rate'])) for k,b in zip(p['pca'],p['by_pca'])]
    print(f, 'chosen', p['chosen_pca'], p['lambda'], 'seconds %.1f'%p['seconds'])
    for c in cells: print('  ',c[0],' '.join('%.6f'%v for v in c[1]))
    rows.append(cells)
print('identical cells:', all(r==rows[0] for r in rows))
