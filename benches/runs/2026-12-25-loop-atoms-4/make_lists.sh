#!/bin/sh
# The fresh Nordland stretches of decision 23-loop-atoms round 4, into the folder given (default /tmp/r4).
D=${L1PLACE_DATA:-/work/shared/datasets}; O=${1:-/tmp/r4}; mkdir -p $O
s() { ls $D/nordland/$1/* | sort | sed -n $2p; }
(s summer 1201,1800; s winter 1201,1800) > $O/nord-e.txt
(s winter 1201,1800; s summer 1201,1800) > $O/nord-e-ws.txt
(s summer 3001,3576; s winter 3001,3576) > $O/nord-f.txt
(s winter 3001,3576; s summer 3001,3576) > $O/nord-f-ws.txt
for season in summer winter; do
  s $season 1201,1800 > $O/$season-e.txt
  s $season 3001,3576 > $O/$season-f.txt
done
wc -l $O/*.txt
