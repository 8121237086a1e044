"""Filter error (core/estimation/filter_error.py, core/numerics/kalman.py).

Checked against what the project did not write: the Riccati solution and the matrix exponential
against scipy's, the estimator on the unstable short-period airframe of Jategaonkar's Table 9.1
(*Flight Vehicle System Identification*, 2nd ed., ch. 9, FVSysID test case 8), and exactly on
noise-free data.
"""
import numpy as np
import pytest
from scipy import linalg

from reentry_id_ros.core.estimation import filter_error as fe
from reentry_id_ros.core.estimation.identification import identify_window
from reentry_id_ros.core.estimation.sensor_knowledge import sensor_knowledge
from reentry_id_ros.core.numerics.kalman import expm, riccati_doubling
from reentry_id_ros.core.simulation.flight import SimulationConfig, simulate_world
from reentry_id_ros.io.estimates import adequacy_values

# Table 9.1 / FVSysID eig_uAC_ID.m: the simulated airframe's Z_w, Z_q, M_w, M_q; Z_de and M_de
# as FVSysID's start-up regression on the book's data gives them (mDefCase08 parOEM), the
# book printing no truth for them.  U0 m/s, Z_q fixed as in the book.
U0, Z_Q = 44.5695, -1.4768
TRUTH = np.array([-1.4249, -6.2632, 0.2163, -3.7067, -12.769])   # Z_w, Z_de, M_w, M_q, M_de
DT = 0.05


def short_period_parts():
    """Return the short period's matrices, affine in (Z_w, Z_de, M_w, M_q, M_de).

    States (w m/s, q rad/s), input delta_e rad, outputs (w, q, a_z m/s^2):
    A = [Z_w, U0 + Z_q; M_w, M_q], B = [Z_de; M_de], a_z = Z_w w + Z_q q + Z_de delta_e.
    """
    a = np.zeros((6, 2, 2))
    b = np.zeros((6, 2, 1))
    c = np.zeros((6, 3, 2))
    d = np.zeros((6, 3, 1))
    a[0, 0, 1] = U0 + Z_Q
    c[0, 0, 0] = c[0, 1, 1] = 1.0
    c[0, 2, 1] = Z_Q
    a[1, 0, 0] = c[1, 2, 0] = 1.0          # Z_w
    b[2, 0, 0] = d[2, 2, 0] = 1.0          # Z_de
    a[3, 1, 0] = 1.0                       # M_w
    a[4, 1, 1] = 1.0                       # M_q
    b[5, 1, 0] = 1.0                       # M_de
    return np.zeros((6, 2)), a, b, np.zeros((6, 3)), c, d


def combined(parts, theta):
    """Return parts[0] + sum_j theta_j parts[1 + j]."""
    return parts[0] + np.tensordot(theta, parts[1:], axes=1)


def closed_loop_flight(seed, noise_std, turbulence_std, n=251):
    """Simulate the book's closed-loop flight: delta_e = pilot + 0.0324 w (FVSysID data).

    The bare airframe is unstable (eigenvalues +0.69 and -5.83 1/s); the pilot flies a
    3-2-1-1 (0.1 rad, 0.5 s unit); ``turbulence_std``: white vertical-gust acceleration
    entering w' (m/s^2 x sqrt(s)); ``noise_std`` (3,) on the outputs.
    """
    rng = np.random.default_rng(seed)
    f0, a, b, h0, c, d = short_period_parts()
    a_true, b_true = combined(a, TRUTH), combined(b, TRUTH)
    c_true, d_true = combined(c, TRUTH), combined(d, TRUTH)
    phi = linalg.expm(a_true * DT)
    gamma = np.linalg.solve(a_true, (phi - np.eye(2)) @ b_true)
    t = np.arange(n) * DT
    units = np.array([3, 2, 1, 1]) * 10
    edges = np.cumsum(np.concatenate([[20], units]))
    pilot = np.zeros(n)
    for k, sign in enumerate((1, -1, 1, -1)):
        pilot[edges[k]:edges[k + 1]] = 0.1 * sign
    x = np.zeros(2)
    outputs, inputs = np.empty((n, 3)), np.empty((n, 1))
    for k in range(n):
        inputs[k] = pilot[k] + 0.0324 * x[0]
        outputs[k] = c_true @ x + d_true @ inputs[k]
        gust = np.array([turbulence_std * np.sqrt(DT) * rng.standard_normal(), 0.0])
        x = phi @ x + gamma @ inputs[k] + gust
    outputs += rng.standard_normal(outputs.shape) * noise_std
    return t, outputs, inputs, f0, a, b, h0, c, d


def short_period_model(outputs, inputs, f0, a, b, h0, c, d):
    """Return the :class:`~.filter_error.AffineModel` of the flight, in deviations from rest."""
    return fe.AffineModel(f0, a, b, h0, c, d, outputs, inputs, DT, np.eye(2)[:, :1])


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_riccati_doubling_is_scipys_discrete_are(seed):
    rng = np.random.default_rng(seed)
    n, p = 8, 11
    phi = linalg.expm(rng.normal(size=(n, n)) * 0.15)     # unstable modes too
    c = rng.normal(size=(p, n))
    e = rng.normal(size=(n, 3))                           # singular Q, as the wind's
    q = e @ np.diag(rng.uniform(1e-4, 1e-1, 3)) @ e.T
    r = rng.uniform(1e-4, 1.0, p)
    reference = linalg.solve_discrete_are(phi.T, c.T, q, np.diag(r))
    assert np.max(np.abs(np.linalg.eigvals(phi))) > 1.0
    assert np.max(np.abs(riccati_doubling(phi, c, q, r) - reference)) < 1e-10 * np.max(
        np.abs(reference))


@pytest.mark.parametrize('scale', [1e-3, 0.3, 5.0])
def test_expm_is_scipys(scale):
    m = np.random.default_rng(4).normal(size=(12, 12)) * scale
    reference = linalg.expm(m)
    assert np.max(np.abs(expm(m) - reference)) < 1e-12 * np.max(np.abs(reference))


def test_kalman_gain_from_the_kernel_is_the_scipy_gain():
    """The innovations of the kernel are those of the gain K = P C^T (C P C^T + R)^-1."""
    _, outputs, inputs, *parts = closed_loop_flight(3, np.array([0.05, 0.005, 0.05]), 0.3)
    model = short_period_model(outputs, inputs, *parts)
    noise = np.array([0.05, 0.005, 0.05])
    fitness = fe.FilterErrorFitness(model, noise, np.ones(1), np.array([], dtype=np.int64))
    theta = np.concatenate([TRUTH, [np.log10(0.3)]])
    run = fitness.innovations(theta[None, :])
    f0, a, b, h0, c, d = (combined(part, TRUTH) for part in parts)
    phi = linalg.expm(a * DT)
    gamma = np.linalg.solve(a, (phi - np.eye(2)) @ b)
    q = np.diag([0.3 ** 2 * DT, 0.0])
    p = linalg.solve_discrete_are(phi.T, c.T, q, np.diag(noise ** 2))
    gain = p @ c.T @ np.linalg.inv(c @ p @ c.T + np.diag(noise ** 2))
    z, expected = outputs[0, :2].copy(), []
    for k in range(1, len(outputs)):
        z = phi @ z + gamma @ inputs[k - 1]
        nu = outputs[k] - c @ z - d @ inputs[k]
        expected.append(nu)
        z = z + gain @ nu
    assert np.max(np.abs(run.innovations[0] - np.array(expected))) < 1e-9


def test_exact_on_noise_free_data():
    _, outputs, inputs, *parts = closed_loop_flight(5, np.zeros(3), 0.0)
    model = short_period_model(outputs, inputs, *parts)
    found = fe.estimate(model, np.array([1e-3, 1e-4, 1e-3]), 0.8 * TRUTH,
                        TRUTH - 0.5 * np.abs(TRUTH), TRUTH + 0.5 * np.abs(TRUTH),
                        process_scale=np.ones(1), biased=np.array([], dtype=np.int64),
                        noise_floor=np.full(3, 1e-9), seed=2, iterations=4)
    assert np.max(np.abs(found.theta[:5] / TRUTH - 1.0)) < 1e-5


@pytest.mark.parametrize('seed', [10, 11])
def test_unstable_short_period_in_turbulence(seed):
    """Table 9.1's case: filter error within 1 % of the truth, the truth within 3 sigma.

    The book reports filter error, stabilised output error and the EKF within 1 % on this
    airframe, output error 48-76 % off; here with measurement noise and turbulence added.
    """
    noise = np.array([0.02, 0.002, 0.02])
    _, outputs, inputs, *parts = closed_loop_flight(seed, noise, 0.5)
    model = short_period_model(outputs, inputs, *parts)
    start = TRUTH * np.array([1.3, 0.7, 0.5, 1.4, 0.7])
    found = fe.estimate(model, noise * 3.0, start, TRUTH - np.abs(TRUTH), TRUTH + np.abs(TRUTH),
                        process_scale=np.ones(1), biased=np.array([2]), seed=seed)
    error = found.theta[:5] - TRUTH
    sigma = np.sqrt(np.diag(found.covariance)[:5])
    assert np.all(np.abs(error / TRUTH) < 0.01), error / TRUTH
    assert np.all(np.abs(error) < 3.0 * sigma), error / sigma
    # the accelerometer's noise is the least well separated from the gusts (a_z sees them
    # through Z_w): its estimate is looser
    assert np.all(np.abs(found.noise_std / noise - 1.0) < [0.25, 0.25, 0.7])
    assert abs(10.0 ** found.theta[5] / 0.5 - 1.0) < 0.3


@pytest.fixture(scope='module')
def reentry_window():
    flight, _ = simulate_world(SimulationConfig(wind='normal', seed=31, duration=3.0,
                                                sensors='realistic'))
    known = sensor_knowledge(flight.imu_noise_std, None)
    window = slice(20, 70)
    return flight, known, window


def test_fem_identifies_a_window_reproducibly(reentry_window):
    flight, known, window = reentry_window
    runs = [identify_window(flight.time[window], flight.states[window], flight.inputs[window],
                            algorithm='fem', imu=flight.imu[window], sensors=known, seed=7)
            for _ in range(2)]
    first, second = runs
    assert first.algorithm == 'fem' and first.info['stage'] == 'fem'
    assert np.array_equal(first.parameters, second.parameters)
    assert np.array_equal(first.identifiable_covariance, second.identifiable_covariance)
    assert np.all(np.isfinite(first.identifiable))
    assert np.all(np.linalg.eigvalsh(first.identifiable_covariance) > 0)
    columns = adequacy_values(first.info)
    assert columns['noise_source'].startswith('airspeed:estimated')
    assert float(columns['whiteness_p_min']) >= 0.0


def test_fem_rejects_non_finite_windows(reentry_window):
    flight, known, window = reentry_window
    states = flight.states[window].copy()
    states[5, 3] = np.nan
    with pytest.raises(ValueError, match='non-finite'):
        fe.filter_error(states, flight.inputs[window], flight.imu[window], 0.03, known)


def test_a_window_whose_filter_diverges_is_published_from_equation_error(
        reentry_window, monkeypatch):
    """No positive-definite innovation covariance at the estimate: the reason, and EE's window."""
    flight, known, window = reentry_window
    args = (flight.time[window], flight.states[window], flight.inputs[window])

    def diverged(*_, **__):
        raise np.linalg.LinAlgError('Matrix is not positive definite')
    ee = identify_window(*args, algorithm='equation_error', imu=flight.imu[window],
                         sensors=known)
    monkeypatch.setattr(fe, 'estimate', diverged)
    with pytest.raises(fe.FilterErrorFailed, match='the filter diverged at the estimate'):
        fe.filter_error(flight.states[window], flight.inputs[window], flight.imu[window], 0.03,
                        known)
    estimate = identify_window(*args, algorithm='fem', imu=flight.imu[window], sensors=known)
    assert estimate.algorithm == 'fem' and estimate.info['stage'] == 'ee'
    assert estimate.info['reason'].startswith('filter error failed: the filter diverged at '
                                              'the estimate (Matrix is not positive definite); '
                                              'equation error published')
    np.testing.assert_array_equal(estimate.parameters, ee.parameters)
    np.testing.assert_array_equal(estimate.identifiable_covariance, ee.identifiable_covariance)
