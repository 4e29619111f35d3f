#!/bin/bash
# usage: timing.sh BINARY LABEL
B=$1; L=$2; O=/tmp/cmp/timing/$L.txt; : > $O
for i in 1 2 3 4 5; do
  $B loops synthetic --density 4 --out /tmp/cmp/t-$L-syn4 >/dev/null 2>&1
  echo "syn4 batch $(grep -o '"ms_per_frame": [0-9.]*' /tmp/cmp/t-$L-syn4/summary.json) load $(cut -d' ' -f1 /proc/loadavg)" >> $O
  $B loops synthetic --density 1 --center --out /tmp/cmp/t-$L-syn1c >/dev/null 2>&1
  echo "syn1 center(process) $(grep -o '"ms_per_frame": [0-9.]*' /tmp/cmp/t-$L-syn1c/summary.json) load $(cut -d' ' -f1 /proc/loadavg)" >> $O
done
