"""ament_flake8 over the package, its tests and setup.py (the ament_python package test)."""
import pytest

from conftest import ROOT

#: What the ament package holds (benchmarks/ and the venv are not part of it).
PATHS = [str(ROOT / 'reentry_id_ros'), str(ROOT / 'test'), str(ROOT / 'setup.py')]


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8(monkeypatch):
    from ament_flake8.main import main_with_errors
    # ament_flake8 walks the working directory looking for AMENT_IGNORE; keep it small.
    monkeypatch.chdir(ROOT / 'resource')
    rc, errors = main_with_errors(argv=PATHS)
    assert rc == 0, f'Found {len(errors)} code style errors / warnings:\n' + '\n'.join(errors)
