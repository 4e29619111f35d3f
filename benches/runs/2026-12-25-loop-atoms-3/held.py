"""Round 3's held-out check: today's held-out runs at τ 0.6 against the winner's (image runs with
blocks at τ_b, the synthetic seeds 9–12 with one atom at 0.6, all read off τ-0.6 runs).
Usage: held.py WINNER_PREFIX TAU_B [ROOT]"""
import sys
from sweep import conditions, flags

HELD_IMAGES = ['nordC-hog', 'nordC-ws-gist', 'gplhalf-hog', 'gplhalf-gist', 'zoom-hog', 'zoom-gist', 'zoom-thumb']
HELD_SYN = [f'syn-s{s}-d{d}' for s in (9, 10, 11, 12) for d in (1, 2, 4)]

prefix, tau_b = sys.argv[1], float(sys.argv[2])
root = sys.argv[3] if len(sys.argv) > 3 else '/tmp/fr'
total_today = total_win = 0
for name in HELD_IMAGES + HELD_SYN:
    today = conditions(f'{root}/heldD_{name}', 0.6)
    win = today if name in HELD_SYN else conditions(f'{root}/{prefix}_{name}', tau_b)
    total_today += sum(today['conds']); total_win += sum(win['conds'])
    print(f"{name:14} today {today['acc']:4d} {today['prec']:.3f} {today['rec']:.3f} {flags(today)}"
          f"  winner {win['acc']:4d} {win['prec']:.3f} {win['rec']:.3f} best {win['best']:.3f} {flags(win)}")
print(f'held-out conditions: today {total_today}, winner {total_win} (of {5 * len(HELD_IMAGES + HELD_SYN)})')
