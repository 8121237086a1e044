"""``reentry-id demo`` end to end, shortened: two windows, a small optimiser."""
import re
import subprocess
import sys

import pytest

pytestmark = pytest.mark.ros


def test_demo_runs_the_nodes_and_reports_from_the_bag(tmp_path):
    result = subprocess.run(
        [sys.executable, '-m', 'reentry_id_ros.cli', 'demo', '--windows', '2', '--population',
         '10', '--iterations', '5', '--rate', '20', '--wind', 'none', '--output-dir',
         str(tmp_path / 'bags')], capture_output=True, text=True, timeout=170, cwd=tmp_path)
    assert result.returncode == 0, result.stdout + result.stderr
    out = result.stdout
    bags = list((tmp_path / 'bags').glob('demo_*.mcap'))
    assert len(bags) == 1
    assert f'estimates read back from {bags[0]}' in out
    rows = re.findall(r'^\s+(\d+)\s+(\d+\.\d\d)\s+\S+\s+(\d+)', out, flags=re.MULTILINE)
    assert [(int(w), float(t)) for w, t, _ in rows] == [(0, 1.47), (1, 2.97)]
    assert 'bag holds every published sample: yes' in out
    assert 'everything shut down cleanly' in out
    logs = list((tmp_path / 'bags').glob('demo_*_logs/*.log'))
    assert sorted(p.stem for p in logs) == ['identifier', 'recorder', 'simulator']
