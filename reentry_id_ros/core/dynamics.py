"""Equations of motion of the reentry vehicle: eqs. (1), (2) and (8) of the paper.

State x (see :mod:`.telemetry`): V_a ft/s, chi, gamma, alpha, beta, mu rad, p, q, r rad/s, h ft.

Translational equations are written once, with the specific force in wind axes
``a_w = (-D, Y, -L) / M - C_wn dV_W/dt``: the wind term is the projection of the wind
acceleration of eq. (6) onto the wind axes, which is exactly how eq. (8) compensates eq. (1)
(e.g. its V_a row is ``-u_W' cos(gamma) cos(chi) - v_W' cos(gamma) sin(chi) + w_W' sin(gamma)``).
Then, with omega_y = (-a_z - g cos(gamma) cos(mu)) / V_a and omega_z = (a_y + g cos(gamma)
sin(mu)) / V_a the pitch and yaw rates of the wind frame:

* V_a'   = a_x - g sin(gamma)
* gamma' = (-a_z cos(mu) - a_y sin(mu) - g cos(gamma)) / V_a
* chi'   = (a_y cos(mu) - a_z sin(mu)) / (V_a cos(gamma))
* alpha' = q - tan(beta) (p cos(alpha) + r sin(alpha)) - omega_y / cos(beta)
* beta'  = p sin(alpha) - r cos(alpha) + omega_z
* mu'    = sec(beta) (p cos(alpha) + r sin(alpha)) + tan(beta) omega_y + sin(gamma) chi'
* p', q', r' Euler's equations of eq. (1) (I_xz = 0); h' = V_a sin(gamma) - w_W (down wind).

The alpha', beta', mu', V_a' rows are eq. (1) as printed (beta' with Y for Y cos(beta), mu'
with the tan(gamma) cos(mu) Y term the printed row drops).  The printed gamma' and chi' rows
((L - M g cos(mu) cos(gamma)) / (M V_a) and (Y + M g sin(mu) cos(gamma)) / (M V_a cos(gamma)))
are the lift-plane rates; they equal the standard rows above at mu = 0 only, so the standard
flat-earth rows are used (see docs/model.md).
"""
import math

from numba import njit

from .vehicle import CHORD, G0, I_XX, I_YY, I_ZZ, MASS, S_REF, SPAN, X_CG, density, \
    speed_of_sound

_DEG = math.pi / 180.0

#: Wind input vector: wind rate in NED (eq. (6)), ft/s^2, then the down component of the wind.
N_WIND_INPUTS = 4


@njit(cache=True)
def aerodynamic_features(x, u, out):
    """Features f of :data:`aerodynamics.FEATURE_NAMES` from state x and inputs u (deg)."""
    airspeed = x[0]
    out[0] = 1.0
    out[1] = x[3] / _DEG
    out[2] = airspeed / speed_of_sound(x[9])
    out[3] = u[0]
    out[4] = u[1]
    out[5] = u[2]
    out[6] = x[4]
    out[7] = x[6] * SPAN / (2.0 * airspeed)
    out[8] = x[7] * CHORD / (2.0 * airspeed)
    out[9] = x[8] * SPAN / (2.0 * airspeed)


@njit(cache=True)
def state_derivative(x, coefficients, wind, out):
    """Time derivative of x into ``out`` from the coefficients (C_L, C_D, C_Y, C_l, C_m, C_n).

    Forces and moments by eq. (2): L, D, Y = C q_bar S_ref; l = C_l q_bar S_ref b;
    m = C_m q_bar S_ref c - x_cg Z; n = C_n q_bar S_ref b + x_cg Y, Z = -D sin(alpha) -
    L cos(alpha).  ``wind`` is (dV_W/dt north, east, down in ft/s^2, w_W down in ft/s).
    """
    airspeed, gamma, alpha, beta, mu = x[0], x[2], x[3], x[4], x[5]
    p, q, r, altitude = x[6], x[7], x[8], x[9]
    chi = x[1]
    q_bar = 0.5 * density(altitude) * airspeed * airspeed
    lift = coefficients[0] * q_bar * S_REF
    drag = coefficients[1] * q_bar * S_REF
    side = coefficients[2] * q_bar * S_REF
    sa, ca = math.sin(alpha), math.cos(alpha)
    sb, cb = math.sin(beta), math.cos(beta)
    sg, cg = math.sin(gamma), math.cos(gamma)
    sm, cm = math.sin(mu), math.cos(mu)
    z_force = -drag * sa - lift * ca
    roll_moment = coefficients[3] * q_bar * S_REF * SPAN
    pitch_moment = coefficients[4] * q_bar * S_REF * CHORD - X_CG * z_force
    yaw_moment = coefficients[5] * q_bar * S_REF * SPAN + X_CG * side

    a_x = -drag / MASS
    a_y = side / MASS
    a_z = -lift / MASS
    wn, we, wd = wind[0], wind[1], wind[2]
    if wn != 0.0 or we != 0.0 or wd != 0.0:
        sc, cc = math.sin(chi), math.cos(chi)
        a_x -= wn * cg * cc + we * cg * sc - wd * sg
        a_y -= (wn * (sm * sg * cc - cm * sc) + we * (sm * sg * sc + cm * cc) + wd * sm * cg)
        a_z -= (wn * (cm * sg * cc + sm * sc) + we * (cm * sg * sc - sm * cc) + wd * cm * cg)

    omega_y = (-a_z - G0 * cg * cm) / airspeed
    omega_z = (a_y + G0 * cg * sm) / airspeed
    chi_dot = (a_y * cm - a_z * sm) / (airspeed * cg)
    body_roll = p * ca + r * sa
    out[0] = a_x - G0 * sg
    out[1] = chi_dot
    out[2] = (-a_z * cm - a_y * sm - G0 * cg) / airspeed
    out[3] = q - sb / cb * body_roll - omega_y / cb
    out[4] = p * sa - r * ca + omega_z
    out[5] = body_roll / cb + sb / cb * omega_y + sg * chi_dot
    out[6] = ((I_YY - I_ZZ) * q * r + roll_moment) / I_XX
    out[7] = ((I_ZZ - I_XX) * p * r + pitch_moment) / I_YY
    out[8] = ((I_XX - I_YY) * p * q + yaw_moment) / I_ZZ
    out[9] = airspeed * sg - wind[3]
