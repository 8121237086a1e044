"""The default pipeline's CPU per window against an earlier commit's, side by side in one run.

Simulates one flight (``--wind``, default normal; ``--sensors``, default realistic) with this
checkout, writes it to an MCAP bag, extracts the package of ``--commit`` (``git archive``) into a
temporary folder, then runs, taking turns for ``--rounds`` rounds, a process of each version that
reads the same bag with its own reader and identifies every window with its own default pipeline
(``identify_flight(flight, algorithm='pipeline', seed=1)``; ``accurate`` before it was renamed).
Each process reports the CPU time (all its threads: ``time.process_time``) and the wall time of
every window; the first window of each process (kernel compilation or cache loading) is left
out.  Prints per round the median CPU and wall per window of each and their ratio, then the
ratio of the medians over all rounds: the machines differ 3-4x from one session to the next,
the ratio measured side by side is what carries over.

Run from the repository root: ``.venv/bin/python benchmarks/pipeline_against_commit.py``
(``--commit f475eb5`` by default, the main of 2026-12-15 that issue 17 measured).
"""
import argparse
import io
import json
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from reentry_id_ros.core.simulation.flight import SimulationConfig, simulate_flight  # noqa: E402
from reentry_id_ros.io.bag import write_flight  # noqa: E402

#: What each version's process runs: its own reader and its own pipeline on the bag.
CHILD = r'''
import json, sys, time
from reentry_id_ros.io.bag import read_flight
try:
    from reentry_id_ros.core.estimation import identification
except ImportError:                      # the layout before core/estimation/
    from reentry_id_ros.core import identification
# the default pipeline's name before it was 'pipeline'
default = 'pipeline' if 'pipeline' in identification.ALGORITHMS else 'accurate'
flight = read_flight(sys.argv[1], min_samples=50)[0]
cpu, wall = [], []
c0, w0 = time.process_time(), time.perf_counter()
for estimate in identification.identify_flight(flight, algorithm=default, seed=1):
    c1, w1 = time.process_time(), time.perf_counter()
    cpu.append(c1 - c0)
    wall.append(w1 - w0)
    c0, w0 = c1, w1
print(json.dumps({'cpu': cpu[1:], 'wall': wall[1:]}))
'''


def extract(commit, folder):
    """Extract ``reentry_id_ros/`` of ``commit`` into ``folder``; return its short hash."""
    archive = subprocess.run(['git', '-C', str(ROOT), 'archive', commit, 'reentry_id_ros'],
                             check=True, capture_output=True).stdout
    with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
        tar.extractall(folder)
    return subprocess.run(['git', '-C', str(ROOT), 'rev-parse', '--short', commit], check=True,
                          capture_output=True, text=True).stdout.strip()


def run_version(package_root, bag):
    """Return {'cpu': [...], 'wall': [...]} per window of the version at ``package_root``."""
    env = {**os.environ, 'PYTHONPATH': str(package_root)}
    done = subprocess.run([sys.executable, '-c', CHILD, str(bag)], env=env,
                          capture_output=True, text=True, cwd=package_root)
    if done.returncode != 0:
        raise SystemExit(f'{package_root}: {done.stderr.strip()}')
    return json.loads(done.stdout.strip().splitlines()[-1])


def main():
    """Print the side-by-side table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--commit', default='f475eb5', help='the earlier commit (default f475eb5)')
    parser.add_argument('--windows', type=int, default=12, help='windows per process (default 12)')
    parser.add_argument('--rounds', type=int, default=3, help='rounds, taking turns (default 3)')
    parser.add_argument('--wind', default='normal',
                        help='wind level of the flight (default normal)')
    parser.add_argument('--sensors', default='realistic',
                        help='sensor level of the flight (default realistic; flight: the air '
                             "data's lag, which calm air leaves undetermined)")
    args = parser.parse_args()
    print(f'load average before: {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)')
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        old = tmp / 'old'
        old.mkdir()
        short = extract(args.commit, old)
        bag = tmp / 'flight.mcap'
        write_flight(bag, simulate_flight(SimulationConfig(
            wind=args.wind, seed=1, sensors=args.sensors, duration=args.windows * 1.5 + 0.03)))
        versions = ((f'{short} (earlier)', old), ('this checkout', ROOT))
        medians = {label: {'cpu': [], 'wall': []} for label, _ in versions}
        print(f'\nthe default pipeline, {args.windows} windows of one flight ({args.wind} winds, '
              f'{args.sensors} sensors; first window of each process left out), {args.rounds} '
              'rounds taking turns')
        print('| round | version | load before | CPU s per window (median) | '
              'wall s per window (median) |')
        print('| ---: | --- | ---: | ---: | ---: |')
        for round_ in range(args.rounds):
            for label, root in versions:
                load = os.getloadavg()[0]
                times = run_version(root, bag)
                for kind in ('cpu', 'wall'):
                    medians[label][kind].append(statistics.median(times[kind]))
                print(f'| {round_ + 1} | {label} | {load:.1f} | {medians[label]["cpu"][-1]:.3f} '
                      f'| {medians[label]["wall"][-1]:.3f} |', flush=True)
    (old_label, _), (new_label, _) = versions
    for kind in ('cpu', 'wall'):
        ratios = [n / o for n, o in zip(medians[new_label][kind], medians[old_label][kind])]
        overall = (statistics.median(medians[new_label][kind])
                   / statistics.median(medians[old_label][kind]))
        print(f'\n{kind.upper()} per window, this checkout / {short}, per round: '
              + ', '.join(f'{r:.2f} x' for r in ratios)
              + f'; of the medians over the rounds: {overall:.2f} x')
    print(f'\nload average after: {os.getloadavg()[0]:.2f}')


if __name__ == '__main__':
    main()
