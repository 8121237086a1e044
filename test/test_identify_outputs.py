"""What ``reentry-id identify`` writes besides the estimates: the figure, undetermined values."""
import csv
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT
from reentry_id_ros.commands import cli
from reentry_id_ros.core.estimation.identification import WindowEstimate
from reentry_id_ros.core.model.parameters import (IDENTIFIABLE_NAMES, PARAMETER_NAMES,
                                                  SPLIT_PARAMETERS)
from reentry_id_ros.experiment.estimate_figure import label, tracks_from_bag
from reentry_id_ros.io.estimates import estimate_row

SAMPLE = ROOT / 'bags' / 'sample_normal'
PNG_MAGIC = b'\x89PNG\r\n\x1a\n'


@pytest.fixture(scope='module')
def identified(tmp_path_factory):
    """Identify three windows of the sample bag with --plot; return (CSV rows, PNG path)."""
    out = tmp_path_factory.mktemp('identify')
    status = cli.main(['identify', str(SAMPLE), '--max-windows', '3', '--no-progress',
                       '--out', str(out / 'e.csv'), '--plot', str(out / 'e.png')])
    assert status == 0
    with open(out / 'e.csv', newline='') as f:
        return list(csv.DictReader(f)), out / 'e.png'


def test_plot_writes_a_png_that_is_not_blank(identified):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.image
    _, path = identified
    assert path.read_bytes()[:8] == PNG_MAGIC
    pixels = matplotlib.image.imread(path)[..., :3]
    assert pixels.shape[0] > 600 and pixels.shape[1] > 900
    assert pixels.std() > 0.05                                  # not one colour
    colours = {tuple(np.round(p, 1)) for p in pixels.reshape(-1, 3)[::7]}
    assert len(colours) > 20                                    # lines, bands, text


def test_every_identifiable_quantity_has_a_readable_label():
    for name in IDENTIFIABLE_NAMES:
        meaning, unit = label(name)
        assert meaning and unit in ('1', '1/deg', '1/rad'), name
    assert label('a12+a21') == ('lift-curve slope C_L,alpha', '1/deg')
    assert label('a51')[1] == '1/rad' and '(' not in label('a51')[0]


def test_the_figure_reads_the_recorded_estimates_fused_estimates_and_truth():
    estimates, fused, truth = tracks_from_bag(SAMPLE)
    assert estimates.values.shape == (10, len(IDENTIFIABLE_NAMES))
    assert fused.values.shape == (10, len(IDENTIFIABLE_NAMES))
    assert truth.shape == (len(IDENTIFIABLE_NAMES),)
    assert np.all(np.diff(estimates.times) == pytest.approx(1.5))
    assert np.all(np.isfinite(estimates.std)) and np.all(np.isfinite(fused.std))
    # the fused estimate is never less certain than the window alone
    assert np.all(fused.std <= estimates.std * (1 + 1e-9))


@pytest.mark.parametrize('plot, reason', [('missing-folder/x.png', 'no folder'),
                                          ('estimates.svg', 'ending .png')])
def test_a_plot_path_that_cannot_be_written_gives_one_line_and_exit_2(tmp_path, plot, reason):
    done = subprocess.run([sys.executable, '-m', 'reentry_id_ros.commands.cli', 'identify',
                           str(SAMPLE), '--no-progress', '--out', str(tmp_path / 'e.csv'),
                           '--plot', str(tmp_path / plot)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('reentry-id: error: --plot ')
    assert reason in lines[0]
    assert not (tmp_path / 'e.csv').exists()        # refused before identifying anything


def test_undetermined_quantities_have_no_relative_error_in_the_csv(identified):
    rows, _ = identified
    for row in rows:
        for name in SPLIT_PARAMETERS:
            assert row[f'std_{name}'] == 'inf' and row[f'relerr_{name}'] == '', name
        for name in ('a11', 'a12+a21', 'a13+a22', 'a52'):
            assert np.isfinite(float(row[f'relerr_{name}'])), name


def _estimate(std):
    parameters = np.linspace(0.01, 0.02, len(PARAMETER_NAMES))
    return WindowEstimate(0, 0.0, 1.47, 'lm', parameters, 1.0, 10, 1, 0.1, std,
                          sum_standard_errors=None if std is None else np.array([1e-4, 1e-3]))


def test_a_relative_error_is_empty_exactly_where_the_standard_error_is_inf():
    truth = np.linspace(0.011, 0.021, len(PARAMETER_NAMES))
    std = np.full(len(PARAMETER_NAMES), 1e-3)
    std[[PARAMETER_NAMES.index(n) for n in SPLIT_PARAMETERS]] = np.inf
    std[PARAMETER_NAMES.index('a41')] = np.inf          # this window does not determine a41
    row = estimate_row(_estimate(std), 1, truth)
    empty = sorted(n[len('relerr_'):] for n, v in row.items() if n.startswith('relerr_')
                   and v == '')
    assert empty == sorted(SPLIT_PARAMETERS + ('a41',))
    assert float(row['relerr_a11']) == pytest.approx((0.01 - 0.011) / 0.011)
    # without standard errors the parts of the sums are still undetermined
    row = estimate_row(_estimate(None), 1, truth)
    assert [row[f'relerr_{n}'] for n in SPLIT_PARAMETERS] == [''] * 4
    assert row['relerr_a41'] != '' and row['std_a41'] == ''


def test_a_campaign_into_a_folder_given_with_a_slash_names_its_summary_once(tmp_path, capsys):
    status = cli.main(['identify', str(SAMPLE), '--out-dir', f'{tmp_path}/', '--engine',
                       'serial', '--algorithm', 'de', '--population', '4', '--iterations', '1',
                       '--max-windows', '1', '--no-progress'])
    assert status == 0
    out = capsys.readouterr().out
    assert f'-> {tmp_path}/campaign.csv' in out and '//' not in out


def test_a_window_that_cannot_be_identified_is_one_line_and_the_others_are_written(
        tmp_path, monkeypatch, capsys):
    from reentry_id_ros.core.estimation import identification
    real = identification.identify_window

    def second_fails(*args, index=0, **kwargs):
        if index == 1:
            raise ValueError('equation error: the window does not determine the 14 quantities')
        return real(*args, index=index, **kwargs)
    monkeypatch.setattr(identification, 'identify_window', second_fails)
    status = cli.main(['identify', str(SAMPLE), '--max-windows', '3', '--no-progress',
                       '--out', str(tmp_path / 'e.csv')])
    assert status == 0
    with open(tmp_path / 'e.csv', newline='') as f:
        assert [row['window'] for row in csv.DictReader(f)] == ['0', '2']
    told = [line for line in capsys.readouterr().err.splitlines() if 'not identified' in line]
    assert told == ['window 1 at 1.50 s not identified: equation error: the window does not '
                    'determine the 14 quantities'], told
