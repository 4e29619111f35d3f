#!/bin/sh
# Decision 24-match-sequence-pace, the probe after adoption: gardens-point routes a little off
# the reference's pace, at the defaults with K from the pace and with K = 20. Lists made by the
# inline script in the decision page (every 12th / 8th query dropped; swapped; every 12th
# reference dropped), in /tmp/NAME-{ref,query}.txt, -gt.csv.
B=${L1PLACE_BIN:-target/release/l1place}
for n in gp109 gp114 gpsw109 gp092; do for extra in "" "--sequence 20"; do
  echo "== $n ${extra:-auto}"
  $B match --reference /tmp/$n-ref.txt --query /tmp/$n-query.txt --gt /tmp/$n-gt.csv --method both \
    $extra --out /tmp/$n-o 2>&1 | grep -E "recall@1|sequence auto" | sed 's/R@5.*//; s/ms\/frame.*|/|/'
done; done
