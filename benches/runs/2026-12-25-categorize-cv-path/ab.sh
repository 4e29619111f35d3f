#!/bin/bash
# Alternating before/after runs of the plain command on the 30-per-class slice.
# usage: ab.sh TAG N
cd /tmp
for i in $(seq 1 $2); do
  for bin in before after; do
    out=/tmp/cvpath-runs/$1-$bin-$i
    load=$(cut -d' ' -f1 /proc/loadavg)
    /usr/bin/time -o $out.time -f "%e %U %S" /tmp/l1place-$bin categorize --train /tmp/cvpath-s15/train --test /tmp/cvpath-s15/test --method l1 --out $out > $out.log 2>&1; s=$(cat $out.time)
    cv=$(python3 -c "import json;print('%.1f'%json.load(open('$out/summary.json'))['pca_selection']['seconds'])")
    echo "$bin run $i load_before $load wall_user_sys $s cv_s $cv"
  done
done
