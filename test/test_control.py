"""The tracking controller: its design checks, its gain-update rule, the closed loop in-process."""
import numpy as np
import pytest

from conftest import ROOT
from reentry_id_ros.core.control.closed_loop import (a_priori_controller, estimate_by_name,
                                                     fly_closed_loop)
from reentry_id_ros.core.control.tracking import (check_design, CommandSchedule, design_model,
                                                  DesignError, limited_gain, NEEDED,
                                                  undetermined)
from reentry_id_ros.core.estimation.a_priori import preset_model
from reentry_id_ros.core.model.parameters import (IDENTIFIABLE_NAMES, PARAMETER_NAMES,
                                                  to_identifiable)
from reentry_id_ros.core.simulation.flight import SimulationConfig
from reentry_id_ros.core.simulation.trim import linearise, trim

DT = 0.03
DAMAGED = str(ROOT / 'config' / 'vehicles' / 'damaged_elevon.yaml')


def a_priori_estimate(relative_std=0.05, **changes):
    """Return (values, std) by name of the a-priori model, some quantities changed by a factor."""
    parameters = preset_model()[0]
    q = to_identifiable(parameters)
    values = dict(zip(PARAMETER_NAMES, parameters.tolist()))
    values.update(zip(IDENTIFIABLE_NAMES, q.tolist()))
    std = {name: relative_std * abs(v) for name, v in values.items()}
    for name in ('a12', 'a21', 'a13', 'a22'):
        std[name] = np.inf
    for name, factor in changes.items():
        values[name.replace('_', '+')] *= factor
    return values, std


def test_the_a_priori_design_is_stable_with_gain_margins_and_an_unstable_loop_is_refused():
    law = a_priori_controller(DT)
    a, b = design_model(*linearise('full', np.zeros((6, 10)), trim(), DT), DT)
    radius, margins = check_design(law.gain, a, b)
    assert radius < 1 and all(r < 1 for r in margins)
    with pytest.raises(DesignError, match='not stable enough'):
        check_design(np.zeros_like(law.gain), a, b)     # the open loop: unstable in pitch


def test_a_needed_quantity_missing_inf_nan_or_too_uncertain_is_undetermined():
    values, std = a_priori_estimate()
    assert undetermined(values, std) == []
    std['a42'] = np.inf
    std['a52'] = 0.5 * abs(values['a52'])
    values['a61'] = np.nan
    del values['a62']
    assert undetermined(values, std) == ['a42', 'a52', 'a61', 'a62']
    assert set(NEEDED) <= set(IDENTIFIABLE_NAMES)


def test_gains_change_only_from_adequate_determined_estimates_after_the_delay():
    law = a_priori_controller(DT, update_delay=1.5, max_change=0.5)
    state = trim().state
    start = law.gain.copy()
    law.offer(1.47, *a_priori_estimate(a52=0.5), adequate=False)
    law.command(3.0, state)
    assert [(c.accepted, c.reason) for c in law.changes] == [(False, 'window flagged inadequate')]
    values, std = a_priori_estimate(a52=0.5)
    std['a43'] = np.inf
    law.offer(2.97, values, std, adequate=True)
    law.command(4.47, state)
    assert law.changes[-1].reason == 'not determined: a43'
    np.testing.assert_array_equal(law.gain, start)
    law.offer(4.47, *a_priori_estimate(a52=0.5), adequate=True)
    law.command(5.94, state)                # 1.47 s after the window: not yet
    assert len(law.changes) == 2
    law.command(5.97, state)
    assert law.changes[-1].accepted and law.changes[-1].reason == 'estimate accepted'
    # half the roll effectiveness: more aileron gain on bank, at most half of the gain's norm
    change = np.linalg.norm(law.gain - start)
    assert 0 < change <= 0.5 * np.linalg.norm(start) + 1e-9
    assert abs(law.gain[1, 2]) > abs(start[1, 2])


def test_limited_gain_moves_at_most_the_fraction_asked():
    current, designed = np.ones((3, 8)), 3 * np.ones((3, 8))
    out = limited_gain(current, designed, 0.25)
    assert np.linalg.norm(out - current) == pytest.approx(0.25 * np.linalg.norm(current))
    np.testing.assert_array_equal(limited_gain(current, 1.1 * current, 0.25), 1.1 * current)
    # bounded adaptation: never farther than max_deviation from the a-priori design
    far = limited_gain(1.4 * current, 3 * current, 1.0, origin=current, max_deviation=0.5)
    assert np.linalg.norm(far - current) == pytest.approx(0.5 * np.linalg.norm(current))


def test_a_schedule_of_the_wrong_shape_or_order_is_refused_in_one_line():
    assert CommandSchedule.from_flat([1.0, 1.0, 0.0, 3.0, 0.0, 10.0]).at(2.0) == (1.0, 0.0)
    with pytest.raises(ValueError, match='multiple of 3'):
        CommandSchedule.from_flat([1.0, 2.0])
    with pytest.raises(ValueError, match='must increase'):
        CommandSchedule.from_flat([3.0, 1.0, 0.0, 1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match='non-finite'):
        CommandSchedule.from_flat([1.0, np.nan, 0.0])


def test_identification_in_the_loop_is_deterministic_and_uses_adequate_windows_only():
    config = dict(wind='normal', seed=23, duration=7.5, sensors='realistic',
                  vehicle=DAMAGED)
    first = fly_closed_loop(SimulationConfig(**config), 'identified')
    again = fly_closed_loop(SimulationConfig(**config), 'identified')
    np.testing.assert_array_equal(first.flight.states, again.flight.states)
    assert [(c.time, c.accepted, c.reason) for c in first.changes] \
        == [(c.time, c.accepted, c.reason) for c in again.changes]
    assert len(first.estimates) == 5 and len(first.changes) == 4   # the last one not yet due
    adequate = {round(end, 6): ok for end, _, ok in first.estimates}
    for change in first.changes:
        assert change.time >= change.window_end + 1.5 - 1e-9
        if change.accepted:
            assert adequate[round(change.window_end, 6)]
    values, std = estimate_by_name(first.estimates[-1][1])
    assert np.isfinite(std['a12+a21']) and np.isinf(std['a12'])


def test_the_oracle_redesigns_at_the_scheduled_damage_and_the_fixed_design_never_changes():
    config = dict(wind='none', seed=3, duration=16.5, sensors='ideal',
                  vehicle=DAMAGED)
    oracle = fly_closed_loop(SimulationConfig(**config), 'oracle')
    fixed = fly_closed_loop(SimulationConfig(**config), 'fixed')
    assert [(round(c.time, 6), c.reason) for c in oracle.changes] \
        == [(15.0, 'the actual vehicle changed')]
    assert fixed.changes == [] and len(fixed.gains) == 1
    for run in (oracle, fixed):
        metrics = run.metrics(damage_time=15.0)
        assert not metrics['lost_control'] and metrics['alpha_rms_deg'] < 1.0


def test_the_control_study_runs_from_the_command_line_and_its_report_regenerates(tmp_path):
    from reentry_id_ros.commands import cli
    out = tmp_path / 'control'
    assert cli.main(['bench', '--study', 'control', '--vehicles', 'damaged', '--winds', 'normal',
                     '--flights', '1', '--workers', '1', '--no-progress',
                     '--out', str(out)]) == 0
    table = (out / 'table.md').read_text()
    rows = [line for line in table.splitlines() if line.startswith('| damaged | normal |')]
    assert [row.split(' | ')[2] for row in rows] == ['fixed', 'identified', 'oracle']
    assert (out / 'history.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    first = (out / 'table.md').read_text()
    assert cli.main(['bench', '--study', 'control', '--report-only', '--out', str(out)]) == 0
    assert (out / 'table.md').read_text() == first
    with pytest.raises(SystemExit) as exit_status:
        cli.main(['bench', '--study', 'control', '--vehicles', 'broken', '--out', str(out)])
    assert exit_status.value.code == 2


@pytest.mark.filterwarnings('ignore::RuntimeWarning')
def test_an_estimate_the_design_cannot_use_is_refused_and_the_controller_flies_on():
    law = a_priori_controller(DT)
    start = law.gain.copy()
    values, std = a_priori_estimate()
    values['a43'] = 1e30           # finite, determined, and no model can be linearised with it
    law.offer(1.47, values, std, adequate=True, centre=np.full(10, np.nan))
    u = law.command(2.97, trim().state)
    assert not law.changes[-1].accepted
    assert law.changes[-1].reason.startswith('design failed: ')
    np.testing.assert_array_equal(law.gain, start)
    assert np.all(np.isfinite(u))


def test_a_window_the_loop_cannot_identify_gives_no_estimate_and_is_counted():
    from reentry_id_ros.core.control.closed_loop import _Identification
    from reentry_id_ros.core.simulation.flight import simulate_world
    flight = simulate_world(SimulationConfig(wind='none', seed=4, duration=1.53))[0]
    identification = _Identification(flight.imu_noise_std, 4, 'pipeline')
    imu = flight.imu[:50].copy()
    imu[10:20] = np.nan                    # the IMU lost for 0.3 s: no estimate, gains kept
    assert identification.window(0, flight.time[:50], flight.states[:50], flight.inputs[:50],
                                 imu) == (None, False)
    assert identification.failed == 1
    fused, _ = identification.window(0, flight.time[:50], flight.states[:50],
                                     flight.inputs[:50], flight.imu[:50])
    assert fused is not None and identification.failed == 1
