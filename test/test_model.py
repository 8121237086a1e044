"""Model tests: parameters, coefficients, trim, control directions, kernel vs reference."""
import numpy as np
import pytest

from reentry_id_ros.core.aerodynamics import coefficient_matrix, full_coefficients, \
    PARAMETER_SLOTS
from reentry_id_ros.core.identification import preset_model
from reentry_id_ros.core.integration import batch_simulate, reference_window, rk4_step
from reentry_id_ros.core.parameters import LOWER_BOUNDS, N_PARAMETERS, PARAMETER_NAMES, \
    UPPER_BOUNDS
from reentry_id_ros.core.simulation import SimulationConfig, simulate_flight
from reentry_id_ros.core.trim import trim
from reentry_id_ros.core.excitation import ExcitationSchedule

DEG = np.pi / 180


def test_parameter_table_consistent():
    reference, fixed = preset_model()
    assert len(PARAMETER_NAMES) == N_PARAMETERS == len(set(PARAMETER_NAMES)) == 16
    assert len(PARAMETER_SLOTS) == N_PARAMETERS
    assert np.all(LOWER_BOUNDS < UPPER_BOUNDS)
    assert np.all(LOWER_BOUNDS == -UPPER_BOUNDS)
    assert np.all((reference > LOWER_BOUNDS) & (reference < UPPER_BOUNDS))
    # the fixed part leaves every parameter slot empty
    for row, col in PARAMETER_SLOTS:
        assert fixed[row, col] == 0.0


def test_keshmiri_sanity_values():
    # facts note: Mach 15, alpha 2 deg, per rad derivatives
    f = np.zeros(10)
    f[0], f[1], f[2] = 1.0, 2.0, 15.0
    base = np.empty(6)
    full_coefficients(f, base)
    f[6] = 1.0
    with_beta = np.empty(6)
    full_coefficients(f, with_beta)
    assert with_beta[2] - base[2] == pytest.approx(-0.371, abs=2e-3)   # C_Y,beta
    assert with_beta[3] - base[3] == pytest.approx(-0.018, abs=5e-4)   # C_l,beta
    assert with_beta[5] - base[5] == pytest.approx(-0.062, abs=1e-3)   # C_n,beta


def test_tangent_model_matches_full_model_near_reference():
    point = trim()
    reference, fixed = preset_model()
    matrix = coefficient_matrix(reference, fixed)
    from reentry_id_ros.core.dynamics import aerodynamic_features
    from reentry_id_ros.core.aerodynamics import linear_coefficients
    features = np.empty(10)
    x = point.state.copy()
    u = point.inputs.copy()
    aerodynamic_features(x, u, features)
    full = np.empty(6)
    linear = np.empty(6)
    full_coefficients(features, full)
    linear_coefficients(matrix, features, linear)
    np.testing.assert_allclose(linear, full, atol=1e-10)
    # away from the reference the first-order model departs from the fifth-order fit
    x[3] += 3 * DEG
    aerodynamic_features(x, u, features)
    full_coefficients(features, full)
    linear_coefficients(matrix, features, linear)
    assert abs(linear[0] - full[0]) > 1e-5


def test_trim_is_an_equilibrium_of_gamma_and_pitch():
    from reentry_id_ros.core.dynamics import aerodynamic_features, state_derivative
    point = trim()
    assert 1.0 < np.degrees(point.state[3]) < 4.0
    assert -30 < point.inputs[0] < 30
    features, coefficients, xdot = np.empty(10), np.empty(6), np.empty(10)
    aerodynamic_features(point.state, point.inputs, features)
    full_coefficients(features, coefficients)
    state_derivative(point.state, coefficients, np.zeros(4), xdot)
    assert abs(xdot[2]) < 1e-9        # gamma' = 0: lift balances weight
    assert abs(xdot[7]) < 1e-9        # q' = 0: pitching moment balanced
    assert xdot[0] < 0                # no thrust: drag decelerates


def test_trimmed_flight_without_wind_holds_for_30_s():
    flight = simulate_flight(SimulationConfig(
        wind='none', duration=30.0, excitation=ExcitationSchedule(enabled=False)))
    x = flight.states
    assert np.max(np.abs(x[:, 3] - x[0, 3])) < 0.2 * DEG     # alpha within 0.2 deg
    assert abs(x[-1, 0] - x[0, 0]) / x[0, 0] < 0.03           # only drag deceleration, < 3 %
    assert np.max(np.abs(x[:, 9] - x[0, 9])) < 500.0          # altitude within 500 ft
    assert np.max(np.abs(x[:, 4])) < 1e-6                     # no lateral motion without input


@pytest.mark.parametrize('surface, output, sign', [
    (0, 7, +1),   # positive elevator: positive C_m, nose up (q > 0)
    (1, 6, +1),   # positive aileron: positive rolling moment (p > 0)
    (2, 8, -1),   # positive rudder: negative C_n (r < 0)
])
def test_each_control_surface_moves_the_response_in_the_documented_direction(
        surface, output, sign):
    point = trim()
    u = point.inputs.copy()
    u[surface] += 1.0
    matrix = coefficient_matrix(*preset_model())
    x = point.state
    for _ in range(5):  # 0.15 s open loop
        x = rk4_step('reduced', matrix, x, u, np.zeros(4), 0.03)
    assert sign * x[output] > 1e-5


def test_batched_kernel_matches_reference_integrator():
    reference, fixed = preset_model()
    point = trim()
    rng = np.random.default_rng(7)
    inputs = point.inputs + rng.normal(0.0, 1.0, (50, 3))
    candidates = np.vstack([reference * (1 + rng.normal(0, 0.2, (30, N_PARAMETERS))),
                            rng.uniform(LOWER_BOUNDS, UPPER_BOUNDS, (10, N_PARAMETERS))])
    batched = batch_simulate(candidates, fixed, point.state, inputs, 0.03)
    for c, candidate in enumerate(candidates):
        plain = reference_window(candidate, fixed, point.state, inputs, 0.03)
        np.testing.assert_allclose(batched[c], plain, rtol=1e-9, atol=1e-12)


def test_same_seed_same_flight_different_seed_different_turbulence():
    config = dict(wind='normal', duration=3.0)
    a = simulate_flight(SimulationConfig(seed=3, **config))
    b = simulate_flight(SimulationConfig(seed=3, **config))
    c = simulate_flight(SimulationConfig(seed=4, **config))
    np.testing.assert_array_equal(a.states, b.states)
    np.testing.assert_array_equal(a.wind, b.wind)
    assert np.max(np.abs(a.wind - c.wind)) > 1.0
    assert np.max(np.abs(a.states - c.states)) > 0.0


def test_recorded_inputs_are_the_applied_deflections():
    flight = simulate_flight(SimulationConfig(wind='none', duration=1.5))
    matrix = coefficient_matrix(flight.truth_parameters, preset_model()[1])
    for k in (0, 10, 30):
        x_next = rk4_step('reduced', matrix, flight.states[k], flight.inputs[k], np.zeros(4),
                          0.03)
        np.testing.assert_allclose(x_next, flight.states[k + 1], rtol=1e-12)
