"""R@1 l1 / nn per run of a results file (run-*.sh output): one line per == block."""
import re, sys
rows, name = {}, None
for line in open(sys.argv[1]):
    if line.startswith("=="):
        name = line[3:].split(" --")[0].strip()
        rows[name] = {}
    m = re.match(r"\s+(l1|nn)\s.*recall@1 ([0-9.]+)", line)
    if m and name:
        rows[name][m.group(1)] = m.group(2)
    m = re.search(r"chose (\w+)", line)
    if m and name:
        rows[name]["chose"] = m.group(1)
for name, r in rows.items():
    print(f"{name:20s} l1 {r.get('l1','-')}  nn {r.get('nn','-')}  {r.get('chose','')}")
