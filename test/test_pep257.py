"""ament_pep257 over the package, its tests and setup.py (the ament_python package test).

The ament convention, except D213 ("summary on the second line"): the project writes the
one-line summary on the line of the opening quotes (D212 style), which PEP 257 allows too.
"""
import pytest

from conftest import ROOT

PATHS = [str(ROOT / 'reentry_id_ros'), str(ROOT / 'test'), str(ROOT / 'setup.py')]


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257(capsys):
    from ament_pep257.main import main
    rc = main(argv=PATHS + ['--add-ignore', 'D213'])
    captured = capsys.readouterr()
    report = '\n'.join(line for line in (captured.out + captured.err).splitlines()
                       if not line.startswith('checking '))
    assert rc == 0, 'Found code style errors / warnings:\n' + report
