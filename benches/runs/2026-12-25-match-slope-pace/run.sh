#!/bin/sh
# Decision 24-match-slope-pace: today's auto (`--max-slope 1` given, so auto keeps slope 1) against
# the rule (`--sequence auto`, slopes from the pace), `--method both`. SETS="name:extra ..." where
# each /tmp/NAME-{ref,query}.txt, -gt.csv exists (make-speed.py, make-gp-pace.py).
B=${L1PLACE_BIN:-target/release/l1place}
for set in $SETS; do
  name=${set%%:*}; extra=$(echo ${set#*:} | tr , ' ')
  [ "$extra" = "$name" ] && extra=
  for rule in "--max-slope 1" ""; do
    echo "== $name ${rule:-rule} $extra"
    $B match --reference /tmp/$name-ref.txt --query /tmp/$name-query.txt --gt /tmp/$name-gt.csv \
      --method both $rule $extra --out /tmp/mslope 2>&1 \
      | grep -E "recall@1|sequence auto|slopes:" | sed 's/ms\/frame.*|/|/; s/R@5.*//; s/consecutive query pairs step/pairs/'
  done
done
