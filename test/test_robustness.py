"""An identifier that knows only what a real one knows (issue 17).

Its inputs, its sensors, its fusion of a changing vehicle, recordings from elsewhere.  The
coverage figures themselves are test_calibration's (off-nominal vehicles) and ``bench --study
robustness``'s.
"""
import numpy as np
import pytest

from reentry_id_ros.commands import cli
from reentry_id_ros.core.estimation.a_priori import AprioriModel
from reentry_id_ros.core.estimation.fusion import CHANGE_SIGMA, ErrorBudget, WindowFusion
from reentry_id_ros.core.estimation.identification import identify_flight
from reentry_id_ros.core.estimation.sensor_knowledge import FlightSensors, sensor_knowledge
from reentry_id_ros.core.model.aerodynamics import coefficient_matrix, full_coefficients
from reentry_id_ros.core.model.sensors import sensor_model, SensorModel
from reentry_id_ros.core.model.vehicle_spec import load_vehicle, random_vehicle
from reentry_id_ros.core.simulation.flight import SimulationConfig, simulate_world
from reentry_id_ros.io import bag
from reentry_id_ros.io import messages as m

REPOSITORY = __import__('pathlib').Path(__file__).resolve().parents[1]


def _flight(vehicle, sensors='realistic', wind='normal', seed=21, windows=4):
    config = SimulationConfig(wind=wind, seed=seed, sensors=sensors, vehicle=vehicle,
                              duration=windows * 1.5 + 0.03)
    return simulate_world(config)[0]


def _identify(flight, **options):
    return [(e.parameters, e.identifiable_covariance)
            for e in identify_flight(flight, algorithm='equation_error', seed=1, **options)]


def test_no_value_of_the_actual_vehicle_reaches_the_identifier(tmp_path):
    """Metadata and truth change nothing; two vehicles behind one sensor, one knowledge.

    The same recording with and without its simulator metadata and truth: the same numbers;
    two vehicle files behind the same sensors: the same sensor knowledge.
    """
    flight = _flight(random_vehicle(3, 0.25))
    full, bare = tmp_path / 'full.mcap', tmp_path / 'bare.mcap'
    bag.write_flight(full, flight)
    flight.metadata, flight.truth_parameters = {}, None
    bag.write_flight(bare, flight)
    with_provenance, _ = bag.read_flight(full)
    without, _ = bag.read_flight(bare)
    assert with_provenance.metadata and with_provenance.truth_parameters is not None
    for (p1, c1), (p2, c2) in zip(_identify(with_provenance), _identify(without)):
        np.testing.assert_array_equal(p1, p2)
        np.testing.assert_array_equal(c1, c2)
    other = _flight(load_vehicle(REPOSITORY / 'config' / 'vehicles' / 'off_nominal.yaml'))
    a, b = sensor_knowledge(flight.imu_noise_std), sensor_knowledge(other.imu_noise_std)
    for name in ('state_noise_std', 'imu_noise_std', 'state_bias_std', 'imu_bias_std'):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert a.source == b.source


def test_a_spec_that_contradicts_the_covariances_warns_and_the_larger_is_used():
    recorded = np.array([0.01, 0.01, 0.01, 2e-4, 2e-4, 2e-4])
    spec = SensorModel('loud', np.zeros(10), 3.0 * recorded)
    known = sensor_knowledge(recorded, spec)
    assert len(known.warnings) == 1 and 'the larger used' in known.warnings[0]
    np.testing.assert_array_equal(known.imu_noise_std, 3.0 * recorded)
    quiet = sensor_knowledge(3.0 * recorded, SensorModel('quiet', np.zeros(10), recorded))
    np.testing.assert_array_equal(quiet.imu_noise_std, 3.0 * recorded)
    # agreeing sources: no warning; covariances unknown (zeros): the spec's noise
    assert not sensor_knowledge(recorded, SensorModel('same', np.zeros(10), recorded)).warnings
    np.testing.assert_array_equal(sensor_knowledge(np.zeros(6), spec).imu_noise_std,
                                  3.0 * recorded)
    # the spec's biases count, never less than the defaults
    flight_level = sensor_knowledge(recorded, sensor_model('flight'))
    assert flight_level.state_bias_std[3] == pytest.approx(np.radians(0.1))
    assert flight_level.air_data_delay == 2


def test_the_air_data_lag_is_found_from_the_data_and_is_the_same_online_and_offline():
    lagged = _flight(random_vehicle(5, 0.1), sensors='flight', wind='strong', windows=6)
    known = FlightSensors(sensor_knowledge(lagged.imu_noise_std))
    delays = [known.for_window(lagged.states[s:s + 50], lagged.inputs[s:s + 50],
                               lagged.imu[s:s + 50], 0.03).air_data_delay
              for s in range(0, 300, 50)]
    assert delays[-1] == 2 and delays[-2] == 2, delays     # the flight level's 2 samples
    prompt = _flight(random_vehicle(5, 0.1), wind='strong', windows=6)
    known = FlightSensors(sensor_knowledge(prompt.imu_noise_std))
    assert all(known.for_window(prompt.states[s:s + 50], prompt.inputs[s:s + 50],
                                prompt.imu[s:s + 50], 0.03).air_data_delay == 0
               for s in range(0, 300, 50))


def test_the_flight_decides_which_air_data_the_imu_reconstructs():
    """Calm air: alpha and beta from the IMU's kinematics; normal winds: as measured.

    A window's own 50 samples put beta's most likely Q / R at 0.01 or below in about one
    normal-wind window in ten with `flight` sensors, and smoothing those windows' beta left
    C_l,beta 20-50 % low, the same sign every time; the median over the flight's windows does
    not (docs/robustness.md, "The flight decides the reconstruction").
    """
    from reentry_id_ros.core.estimation.equation_error import equation_error
    for wind, expected in (('none', True), ('normal', False)):
        flight = _flight(random_vehicle(23310, 0.2), sensors='flight', wind=wind, seed=23310,
                         windows=6)
        known = FlightSensors(sensor_knowledge(flight.imu_noise_std))
        for s in range(0, 300, 50):
            window = flight.states[s:s + 50], flight.inputs[s:s + 50], flight.imu[s:s + 50]
            sensors = known.for_window(*window, 0.03)
            assert s == 0 or (4 in sensors.explained_channels) == expected, (wind, s)
        assert expected or 3 not in sensors.explained_channels
        assert 'reconstructed from the IMU' in sensors.source
        used = equation_error(*window, 0.03, sensors).info['reconstruction_ratios']
        assert (4 in used) == expected, (wind, used)


def test_the_lags_the_data_do_not_exclude_widen_the_window_and_a_stated_lag_does_not(
        monkeypatch):
    from reentry_id_ros.core.estimation.reconstruction import plausible_delays
    # decisive scores keep one lag; scores within their noise keep the whole span
    assert plausible_delays([[0.0, -2.4, -2.6, -0.2, 0.1]] * 3, 2) == (2,)
    assert plausible_delays([[0.0, 0.15, 0.34, 0.46, 0.61]] * 10, 0) == (0,)
    assert plausible_delays([[0.0, 0.03, 0.03, -0.03, 0.01]], 0) == (0, 1, 2, 3, 4)
    # calm air, `flight` sensors (0.05 deg, 2 samples of lag): the lag is not determined
    calm = _flight(random_vehicle(6607, 0.15), sensors='flight', wind='none', seed=6607,
                   windows=4)
    found = FlightSensors(sensor_knowledge(calm.imu_noise_std))
    stated = sensor_knowledge(calm.imu_noise_std, spec=sensor_model('flight'))
    from reentry_id_ros.core.estimation.equation_error import equation_error
    for s in range(0, 200, 50):
        window = calm.states[s:s + 50], calm.inputs[s:s + 50], calm.imu[s:s + 50]
        sensors = found.for_window(*window, 0.03)
        untold = equation_error(*window, 0.03, sensors)
        told = equation_error(*window, 0.03, stated)
    lags = [k for k in untold.budget.common if k.startswith('air_data_lag_')]
    assert len(sensors.air_data_delays) > 1 and 2 in sensors.air_data_delays
    assert len(lags) == len(sensors.air_data_delays) - 1
    assert not any(k.startswith('air_data_lag_') for k in told.budget.common)
    moves = sum(np.outer(untold.budget.common[k], untold.budget.common[k]) for k in lags)
    assert np.all(np.diag(untold.covariance) >= np.diag(moves))
    assert np.diag(moves)[1] > 0.1 * untold.covariance[1, 1]   # the lift-curve slope's

    # a plausible lag whose solve fails is left out; the window is still published
    from reentry_id_ros.core.estimation import equation_error as module
    real, failing = module.aligned, max(sensors.air_data_delays)

    def aligned(states, inputs, imu, delay):
        if delay == failing and delay != sensors.air_data_delay:
            raise np.linalg.LinAlgError('singular')
        return real(states, inputs, imu, delay)

    monkeypatch.setattr(module, 'aligned', aligned)
    partial = equation_error(*window, 0.03, sensors)
    assert set(partial.budget.common) == set(untold.budget.common) - {f'air_data_lag_{failing}'}
    np.testing.assert_array_equal(partial.identifiable, untold.identifiable)


def test_the_fused_quantity_is_a_mean_of_its_own_windows_and_its_covariance_is_its_errors():
    # windows whose errors correlate -0.5 to -0.99 between two quantities, each window its
    # own: the optimal gain moves each quantity by the other's innovation and leaves it outside
    # its windows' values in 12 % of the updates (measured); this gain keeps each inside, and
    # its covariance is the estimate's (Monte Carlo: 2000 flights of 6 windows)
    rng = np.random.default_rng(7)
    covariances = []
    for _ in range(6):
        rho, std = rng.uniform(-0.99, -0.5), rng.uniform(0.5, 2.0, 2) * [1.0, 3.0]
        covariances.append(np.array([[1.0, rho], [rho, 1.0]]) * np.outer(std, std))
    fusion = WindowFusion(2, np.zeros(2))
    errors = []
    for _ in range(2000):
        fusion.reset()
        values = []
        for covariance in covariances:
            values.append(np.linalg.cholesky(covariance) @ rng.standard_normal(2))
            fused = fusion.update(values[-1], covariance)
            assert np.all(fused.estimate >= np.min(values, axis=0) - 1e-12)
            assert np.all(fused.estimate <= np.max(values, axis=0) + 1e-12)
        errors.append(fused.estimate)
    np.testing.assert_allclose(np.cov(np.array(errors).T), fused.covariance, rtol=0.1)


def _fusion_run(change_at=None, windows=20, seed=0, follows=1.0):
    """Fuse a synthetic flight: quantities that follow ``follows`` x a model's trend.

    One build-up term per quantity, plus a constant offset.
    """
    rng = np.random.default_rng(seed)
    sigma = np.full(3, 0.01)
    fusion = WindowFusion(3, np.zeros(3), trends=3)
    trend = np.cumsum(rng.normal(0.0, 0.2, (windows, 3)), axis=0)   # 20 sigma per window
    offset = np.array([0.1, -0.2, 0.3])
    states = []
    for w in range(windows):
        truth = follows * trend[w] + offset + (np.array([0.0, 0.5, 0.0]) if change_at
                                               is not None and w >= change_at else 0.0)
        z = truth + rng.normal(0.0, sigma)
        drift = None if w == 0 else np.diag(trend[w] - trend[w - 1])
        states.append((truth, fusion.update(z, np.diag(sigma ** 2), None, drift)))
    return fusion, states


def test_the_fusion_learns_how_much_of_the_models_trend_the_vehicle_follows():
    for follows in (1.0, 0.5, 0.0):
        fusion, states = _fusion_run(follows=follows)
        truth, last = states[-1]
        assert fusion.changes == 0
        assert np.all(np.abs(last.estimate - truth) <= 3.0 * last.standard_errors)
        factors, sd = fusion.state[3:], np.sqrt(np.diag(fusion.covariance)[3:])
        assert np.all(np.abs(factors - follows) <= 3.0 * sd) and np.all(sd < 0.2), \
            (follows, factors, sd)


def test_the_fusion_follows_the_models_trend_and_detects_a_change_of_the_vehicle():
    fusion, states = _fusion_run()
    assert fusion.changes == 0
    truth, last = states[-1]
    assert np.all(np.abs(last.estimate - truth) <= 3.0 * last.standard_errors)
    # windows fused: tighter than one (not much: the trend factors may walk, and the trend
    # moves 20 sigma per window)
    assert last.standard_errors[0] < 0.01
    fusion, states = _fusion_run(change_at=10)
    assert [s.changes for _, s in states][9:11] == [0, 1]  # detected at the change's window
    assert fusion.changes == 1
    for truth, state in states[11:]:                      # re-converged at once, and stays
        assert np.all(np.abs(state.estimate - truth) <= 3.0 * state.standard_errors)
    assert states[10][1].innovation_chi2 > CHANGE_SIGMA ** 2
    fusion.reset()
    assert fusion.windows == 0 and fusion.estimate is None and fusion.changes == 1


def test_trend_factors_that_move_every_quantity_are_learned_and_never_grow_less_certain():
    # two build-up terms, each moving all six quantities, windows 100x narrower than a
    # window's trend move: every quantity's innovation informs each factor.  Each summed with
    # its own scalar gain, the factors' variance grew 25x per update, the factors reached
    # 1e12 and the change at window 10 went undetected (measured before 2026-12-25's fix)
    rng = np.random.default_rng(3)
    quantities, terms, sigma = 6, 2, 0.01
    fusion = WindowFusion(quantities, np.zeros(quantities), trends=terms)
    weights = rng.uniform(0.5, 1.5, (terms, quantities))
    level = np.cumsum(rng.normal(0.0, 0.2, (20, terms)), axis=0)
    for w in range(20):
        truth = 0.8 * level[w] @ weights + (np.eye(quantities)[1] * 0.5 if w >= 10 else 0.0)
        drift = None if w == 0 else (level[w] - level[w - 1])[:, None] * weights
        predicted = (None if w == 0 else np.diag(fusion.covariance)[quantities:]
                     + fusion.trend_walk_std ** 2)
        state = fusion.update(truth + rng.normal(0.0, sigma, quantities),
                              np.diag(np.full(quantities, sigma ** 2)), None, drift)
        if predicted is not None:
            assert np.all(np.diag(fusion.covariance)[quantities:] <= predicted), w
        assert state.changes == (1 if w >= 10 else 0), w
    factors, sd = fusion.state[quantities:], np.sqrt(np.diag(fusion.covariance)[quantities:])
    assert np.all(np.abs(factors - 0.8) <= 3.0 * sd) and np.all(sd < 0.2), (factors, sd)
    assert np.all(np.abs(state.estimate - truth) <= 3.0 * state.standard_errors)


def test_common_errors_are_not_averaged_away_and_the_structure_part_is_the_latest():
    fusion = WindowFusion(1, np.zeros(1))
    budget = ErrorBudget(np.array([[1.0]]), np.array([[0.5]]), {'bias': np.ones(1)})
    for _ in range(25):
        state = fusion.update(np.zeros(1), budget.covariance, budget)
    # the independent part fuses to 1/25, the common part stays, so does the structure part
    assert budget.covariance[0, 0] == 2.5
    assert state.covariance[0, 0] == pytest.approx(1.0 + 1.0 / 25 + 0.5)


def test_a_common_error_that_moves_each_window_differently_partly_cancels():
    # the consider update: a bias that moves the estimate by +1 and -1 in turn fuses to
    # about 0 (the same windows without labels would keep its whole 1-sigma)
    fusion = WindowFusion(1, np.zeros(1))
    for w in range(24):
        sign = 1.0 if w % 2 == 0 else -1.0
        budget = ErrorBudget(np.array([[1.0]]), np.zeros((1, 1)), {'bias': np.array([sign])})
        state = fusion.update(np.zeros(1), budget.covariance, budget)
    moves = fusion.common['bias'][0]
    assert abs(moves) < 0.1
    assert state.covariance[0, 0] == pytest.approx(fusion.covariance[0, 0] + moves ** 2)
    assert state.covariance[0, 0] < 0.15


def test_identify_remaps_topics_of_a_recording_from_elsewhere(tmp_path, capsys):
    flight = _flight(None, windows=2)
    original = tmp_path / 'contract.mcap'
    bag.write_flight(original, flight)
    names = {m.STATES_TOPIC: '/vehicle/air_data', m.IMU_TOPIC: '/vehicle/imu'}
    renamed = tmp_path / 'elsewhere.mcap'
    with bag.BagWriter(renamed) as writer:
        for topic, _, log_time, msg in bag.read_messages(original):
            writer.register(names.get(topic, topic), m.TOPIC_TYPES[topic])
            writer.write(names.get(topic, topic), log_time, msg)
    back, _ = bag.read_flight(renamed, remap={v: k for k, v in names.items()})
    np.testing.assert_array_equal(back.states, flight.states)
    np.testing.assert_allclose(back.imu, flight.imu, rtol=1e-15)    # via m/s^2
    out = tmp_path / 'e.csv'
    assert cli.main(['identify', str(renamed), '--out', str(out), '--no-progress',
                     '--algorithm', 'equation_error', '--remap', '/vehicle/imu:=/reentry/imu',
                     '--remap', '/vehicle/air_data:=/reentry/states']) == 0
    assert cli.main(['identify', str(renamed), '--out', str(out), '--no-progress']) == 2
    assert '/reentry/states' in capsys.readouterr().err
    with pytest.raises(SystemExit) as stop:
        cli.main(['identify', str(renamed), '--remap', 'vehicle/imu=/reentry/imu'])
    assert stop.value.code == 2


def test_a_bad_sensor_spec_is_one_line_and_exit_status_2(tmp_path, capsys):
    flight = _flight(None, windows=2)
    path = tmp_path / 'f.mcap'
    bag.write_flight(path, flight)
    spec = tmp_path / 'bad.yaml'
    spec.write_text('name: s\nair_data: {angle_of_attack: {noise_std: -1}}\nimu: {}\n')
    assert cli.main(['identify', str(path), '--sensor-spec', str(spec), '--no-progress',
                     '--out', str(tmp_path / 'e.csv')]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'bad.yaml' in err[0] and 'angle_of_attack' in err[0], err


@pytest.mark.parametrize('method', ['pipeline', 'fem'])
def test_the_robustness_study_scores_the_method_asked_on_the_same_flights(tmp_path, method):
    import json
    from reentry_id_ros.commands import cli
    out = tmp_path / method
    assert cli.main(['bench', '--study', 'robustness', '--worlds', 'own', '--winds', 'normal',
                     '--flights', '1', '--windows', '2', '--workers', '1', '--no-progress',
                     '--method', method, '--out', str(out)]) == 0
    results = json.loads((out / 'results.json').read_text())
    assert results['settings']['method'] == method
    [flight] = results['flights']
    assert flight['seed'] == 9000 and len(flight['windows']) == 2
    # the pipeline says which of its estimates it published (ee, combined, oe)
    stages = {w['stage'] for w in flight['windows']}
    assert stages == {'fem'} if method == 'fem' else stages <= {'ee', 'combined', 'oe'}
    assert '| own | normal |' in (out / 'table.md').read_text()


def test_a_lost_flight_is_scored_up_to_its_last_finite_sample_and_untrimmable_draws_redrawn(
        monkeypatch):
    from reentry_id_ros.core.model.telemetry import Flight
    from reentry_id_ros.experiment import robustness
    n = 120
    states = np.zeros((n, 10))
    imu = np.zeros((n, 6))
    imu[60:, 2] = np.nan            # a vehicle that blew up at sample 60
    flight = Flight(np.arange(n) * 0.03, states, np.zeros((n, 3)), imu=imu,
                    true_states=states, true_imu=imu)
    cut = robustness.until_lost(flight)
    assert cut.n_samples == 60 and np.all(np.isfinite(cut.imu))
    assert robustness.until_lost(cut) is cut
    # a draw without a level trim is drawn again, from the seed: the same seed, the same vehicle
    tried = []
    real = robustness.ActualVehicle

    def first_fails(vehicle):
        tried.append(vehicle)
        if len(tried) == 1:
            raise RuntimeError('trim failed')
        return real(vehicle)
    monkeypatch.setattr(robustness, 'ActualVehicle', first_fails)
    drawn = robustness.trimmable_random_vehicle(7)
    assert len(tried) == 2 and drawn == tried[1] and drawn != tried[0]
    monkeypatch.setattr(robustness, 'ActualVehicle', real)
    assert robustness.trimmable_random_vehicle(7) == robustness.trimmable_random_vehicle(7)


def test_the_a_priori_remainder_is_the_databases_orders_beyond_the_windows_model():
    model = AprioriModel()
    centre = np.array([1.0, 6.0, 15.0, 1.0, 0.5, -0.5, 0.0, 0.0, 0.0, 0.0])
    _, fixed = model.expansion(centre)
    matrix = coefficient_matrix(model.expansion(centre)[0], fixed)
    terms, curvature = model.curvature(centre)
    features = np.repeat(centre[None], 5, axis=0)
    features[:, 1] += np.array([-3.0, -1.0, 0.0, 1.0, 3.0])      # alpha swings, deg
    remainder = model.remainder(features, centre, matrix, terms, curvature)
    full = np.empty(6)
    full_coefficients(features[4], full)
    second = sum(v * (features[4, i] - centre[i]) * (features[4, j] - centre[j])
                 for (r, i, j), v in zip(terms, curvature) if r == 1)
    assert remainder[4, 1] == pytest.approx(full[1] - matrix[1] @ features[4] - second)
    np.testing.assert_allclose(remainder[2], 0.0, atol=1e-12)   # at the centre, none
    # third order: odd in the swing, and 9x as large for 3x the swing beyond the quadratic
    assert remainder[4, 1] * remainder[0, 1] < 0
    assert abs(remainder[4, 1]) > 5.0 * abs(remainder[3, 1]) > 0
    np.testing.assert_array_equal(AprioriModel('reduced').remainder(
        features, centre, matrix, terms, curvature), 0.0)
