"""The shuffled and swapped gardens-point sets of decision 24-match-select-default (in /tmp)."""
import csv, os, random
G = os.environ.get("GARDENS", "/work/shared/datasets/gardens-point")
q = sorted(os.listdir(G + "/query"))
perm = list(range(len(q)))
random.Random(23).shuffle(perm)
d = "/tmp/gp-shuffled/query"
os.makedirs(d, exist_ok=True)
os.makedirs("/tmp/gp-swap", exist_ok=True)
for p, o in enumerate(perm):
    link = os.path.join(d, "%04d%s" % (p, os.path.splitext(q[o])[1]))
    if not os.path.lexists(link):
        os.symlink(os.path.join(G, "query", q[o]), link)
rows = list(csv.reader(open(G + "/gt_pairs.csv")))
inv = {o: p for p, o in enumerate(perm)}
with open("/tmp/gp-shuffled/gt_pairs.csv", "w") as f:
    f.writelines("%d,%s\n" % (inv[int(a)], b) for a, b in rows)
with open("/tmp/gp-swap/gt_pairs.csv", "w") as f:
    f.writelines("%s,%s\n" % (b, a) for a, b in rows)
