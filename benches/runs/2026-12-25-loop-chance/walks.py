"""Round 5: false loops accepted (`loops --method l1`, every accepted loop is false) on the Nordland
walks that walks.sh wrote. KIND=choice|held; B = the binary; extra arguments go to every run."""
import json, os, subprocess, sys, glob
B = os.environ.get('B', '/work/wt-chance/target/release/l1place')
L = os.environ.get('LISTS', '/tmp/r5'); kind = os.environ.get('KIND', 'choice'); tag = os.environ.get('TAG', 'run')
total = 0
for walk in sorted(glob.glob(f'{L}/walk-{kind}-*.txt')):
    for desc in ('hog:64x48', 'gist'):
        name = os.path.basename(walk)[5:-4] + '-' + desc.split(':')[0]
        r = subprocess.run([B, 'loops', walk, '--descriptor', desc, '--method', 'l1', '--out', f'{L}/out-{tag}-{name}',
                            '--json', *sys.argv[1:]], capture_output=True, text=True)
        if r.returncode:
            raise SystemExit(f'{name}: {r.stderr.strip()[:300]}')
        accepted = json.loads(r.stdout)['methods']['l1']['accepted']
        total += accepted
        print(f'{name:26} {accepted:3d}', flush=True)
print(f'false loops: {total}')
