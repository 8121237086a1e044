"""Does the identifier keep up with the closed loop? Latency of every estimate over DDS.

Runs ``reentry-id demo --closed-loop`` (simulator on external control, controller, identifier,
recorder; the damaged-elevon vehicle) at each real-time factor of ``--rates`` in turn, side by
side on this machine, and prints per rate: the identifier's latency per window (wall s from the
window's last sample to its published estimate; in flight time = wall x rate, against the
window's 1.5 s), and how many of the controller's decisions came after they were due
(``update_delay``, 1.5 s of flight after the window's end: such a loop is no longer the
deterministic one of the in-process study).

    .venv/bin/python benchmarks/closed_loop_latency.py [--rates 1,10] [--windows 20]
"""
import argparse
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
REENTRY_ID = Path(sys.executable).with_name('reentry-id')
LATENCY = re.compile(r'window (\d+) .* latency (\S+) s')
WINDOW_S = 1.5


def run(rate, windows, work_dir):
    """Fly one closed-loop demo at ``rate``; return (latencies wall s, late decisions, status)."""
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    env.pop('ROS_DOMAIN_ID', None)
    name = f'latency_{rate:g}'.replace('.', '_')
    result = subprocess.run(
        [str(REENTRY_ID), 'demo', '--closed-loop', '--rate', str(rate), '--windows',
         str(windows), '--vehicle', str(ROOT / 'config' / 'vehicles' / 'damaged_elevon.yaml'),
         '--output-dir', str(work_dir), '--name', name, '--timeout', '600'],
        capture_output=True, text=True, cwd=work_dir, env=env)
    identifier = (work_dir / f'{name}_logs' / 'identifier.log').read_text()
    controller = (work_dir / f'{name}_logs' / 'controller.log').read_text()
    latencies = [float(m.group(2)) for m in LATENCY.finditer(identifier)]
    late = controller.count('later than due')
    return latencies, late, result.returncode


def main(argv=None):
    """Run the benchmark; print one block per rate."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--rates', default='1,10', help='real-time factors (default 1,10)')
    parser.add_argument('--windows', type=int, default=20, help='windows per flight')
    args = parser.parse_args(argv)
    print(f'machine: {os.cpu_count()} cores; closed loop of {args.windows} windows of '
          f'{WINDOW_S:g} s, damaged-elevon vehicle, normal winds')
    with tempfile.TemporaryDirectory() as tmp:
        for rate in (float(r) for r in args.rates.split(',')):
            latencies, late, status = run(rate, args.windows, Path(tmp))
            if not latencies:
                print(f'rate {rate:g}: no window estimated (demo exit status {status})')
                continue
            flight = [x * rate for x in latencies]
            print(f'rate {rate:g}x: {len(latencies)} estimates; latency wall s median '
                  f'{sorted(latencies)[len(latencies) // 2]:.3f}, max {max(latencies):.3f}; '
                  f'in flight time max {max(flight):.2f} s (window {WINDOW_S:g} s: '
                  f'{"under" if max(flight) < WINDOW_S else "NOT under"}); controller '
                  f'decisions after they were due: {late}; demo exit status {status}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
