# Copyright 2026 The wheelflat_ros Authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""Wheel-rail contact (Eqs. 32-50) and unilateral pads (Eqs. 15-17).

The contact window is a fan of NP directions ``psi_k`` from the wheel
centre, fixed in a frame that moves with the wheel (the paper's Psi_k of
Eq. 32); the directions are chosen so that a round wheel's surface points
are evenly spaced in x.  At point k the wheel surface is at horizontal
offset ``s_k = r_k sin psi_k`` and ``gap_k = R0 - r_k cos psi_k`` above the
nominal circle's lowest point, with ``r_k`` the polar radius of the profile
at wheel angle ``psi_k - beta`` (wheel.surface_point).  Then

* penetration (Eq. 32, small slopes):
  ``delta_k = w(x_c + s_k) - q_bg1 - gap_k``;
* penetration rate in the moving window (Eq. 34):
  ``ddelta_k = w_dot + (V + ds_k/dt) w' - q_bg1_dot - d gap_k / dt``,
  zero for a round wheel rolling steadily on a smooth rail;
* force (Eq. 36 with the damping factor of Eq. 40):
  ``f_k = k_k delta_k^n D(ddelta_k) H(delta_k)``,
  ``D = 1 + 3/4 (1 - e^2) ddelta / delta_max``.

The distributed model (n = 1) gives each point the Winkler stiffness
``k_k = kappa h_k`` with ``kappa = E_ekv / sqrt(2)`` and ``h_k`` the
trapezoidal weight of the points' actual x spacing; for a round wheel the
sum is the Hertz law (4/3) E_ekv sqrt(R)
delta0^(3/2) (see docs/MODEL.md).  The Hertz model is one point under the
centre with n = 3/2 and ``k = (4/3) E_ekv sqrt(R_W)`` (Eqs. 36-39).

The rail receives ``-f_k N(x_k)`` through the beam shape functions (Eq. 49),
the wheel mass ``+f_k`` (Eq. 50).  Everything works on the *local* unknowns
of the nonlinear set: the rail unknowns under the window, then m_bg1, then
the two unknowns (rail, sleeper) of each voided pad.
"""

import math

import numba
import numpy as np

from .rail import shape_at
from .wheel import surface_point


def equivalent_modulus(e_rail, nu_rail, e_wheel, nu_wheel):
    """E_ekv of Eq. 38."""
    return 1.0 / ((1.0 - nu_rail**2) / e_rail + (1.0 - nu_wheel**2) / e_wheel)


def hertz_force(e_ekv, radius, penetration):
    """Single-point Hertz law F = (4/3) E_ekv sqrt(R) delta^(3/2) (Eqs. 36-37)."""
    return 4.0 / 3.0 * e_ekv * math.sqrt(radius) * max(penetration, 0.0) ** 1.5


def window_directions(half_width, n_points, nominal_radius):
    """Directions psi_k whose round-wheel surface points are evenly spaced in x."""
    return np.arcsin(np.linspace(-half_width, half_width, n_points) / nominal_radius)


def trapezoid_weights(points):
    """Quadrature weights h_k of the window points (trapezoidal rule)."""
    h = np.zeros_like(points)
    d = np.diff(points)
    h[:-1] += 0.5 * d
    h[1:] += 0.5 * d
    return h


@numba.njit(cache=True, nogil=True)
def window_geometry(table, nominal_radius, psi, sin_psi, cos_psi, beta, spin, kappa,
                    hertz_coef, offset, offset_rate, gap, gap_rate, radius, stiffness):
    """Wheel surface over the window at flat angle ``beta``; contact stiffnesses.

    Fills, per window point, the horizontal offset and gap of the wheel
    surface (and their rates; beta decreases at ``spin``), the polar radius,
    and the point stiffness: ``kappa h_k`` (distributed) or, for the
    single-point Hertz model (``hertz_coef`` = 4/3 E_ekv > 0),
    ``hertz_coef sqrt(R_W)`` with R_W the polar radius (Eqs. 37, 39).
    """
    n = psi.shape[0]
    for k in range(n):
        s, g, s_rate, g_rate, r = surface_point(table, nominal_radius, sin_psi[k],
                                                cos_psi[k], psi[k] - beta, spin)
        offset[k] = s
        gap[k] = g
        offset_rate[k] = s_rate
        gap_rate[k] = g_rate
        radius[k] = r
    if hertz_coef > 0.0:
        stiffness[0] = hertz_coef * math.sqrt(radius[0])
        return
    for k in range(n):
        lo = offset[k - 1] if k > 0 else offset[k]
        hi = offset[k + 1] if k < n - 1 else offset[k]
        stiffness[k] = kappa * 0.5 * (hi - lo)


@numba.njit(cache=True, nogil=True, inline='always')
def _rail_bound(u, n_rail, element_length):
    """Bound the rail height over the window's elements from above.

    On a Hermite element |N2|, |N4| <= 4/27 L, so w <= max w_i + 0.3 L max|theta_i|;
    L max|theta| is used.  Points whose gap exceeds bound - q_bg1 cannot touch.
    """
    top = -1e30
    for i in range(n_rail // 2):
        h = u[2 * i] + abs(u[2 * i + 1]) * element_length
        if h > top:
            top = h
    return top


@numba.njit(cache=True, nogil=True)
def nonlinear_forces(u, v, node_first, n_rail, iq1, x_centre, element_length, n_elements,
                     offset, offset_rate, gap, gap_rate, stiffness, exponent,
                     damping_factor, rate_coef, speed, void_rail, void_sleeper, void_gap,
                     pad_k, pad_c, force, jac):
    """Nonlinear forces on the local unknowns and their Jacobian.

    ``u``, ``v``: local displacements and velocities (the first ``n_rail``
    are the rail unknowns from node ``node_first`` on); ``rate_coef`` is
    d(velocity)/d(displacement) of the integrator (gamma / (beta dt) for
    Newmark, 0 for statics); ``damping_factor`` is 3/4 (1 - e^2) / delta_max
    (0 disables Eq. 40).  Fills ``force`` and ``jac`` = d force / d u.

    Returns (normal contact force, largest penetration, points in contact).
    """
    m = u.shape[0]
    for i in range(m):
        force[i] = 0.0
        for j in range(m):
            jac[i, j] = 0.0
    n = np.empty(4)
    dn = np.empty(4)
    ddn = np.empty(4)
    total = 0.0
    max_pen = -1e30
    touching = 0
    reach = _rail_bound(u, n_rail, element_length) - u[iq1]
    for k in range(offset.shape[0]):
        if gap[k] >= reach:
            if reach - gap[k] > max_pen:
                max_pen = reach - gap[k]
            continue
        x = x_centre + offset[k]
        e = min(max(int(x / element_length), 0), n_elements - 1)
        shape_at(x / element_length - e, element_length, n, dn, ddn)
        base = 2 * (e - node_first)
        advect = speed + offset_rate[k]
        w = 0.0
        w_rate = 0.0
        for a in range(4):
            w += n[a] * u[base + a]
            w_rate += n[a] * v[base + a] + advect * dn[a] * u[base + a]
        pen = w - u[iq1] - gap[k]
        if pen > max_pen:
            max_pen = pen
        if pen <= 0.0:
            continue
        touching += 1
        d = 1.0 + damping_factor * (w_rate - v[iq1] - gap_rate[k])
        if d <= 0.0:
            continue
        kp = stiffness[k]
        if exponent == 1.0:
            elastic = kp * pen
            slope = kp
        else:
            elastic = kp * pen ** exponent
            slope = exponent * kp * pen ** (exponent - 1.0)
        f = elastic * d
        total += f
        # df/du = (slope D + elastic c_e rate_coef) B + elastic c_e advect B'
        ds = slope * d + elastic * damping_factor * rate_coef
        dv = elastic * damping_factor * advect
        for a in range(4):
            force[base + a] -= f * n[a]
        force[iq1] += f
        for a in range(4):
            ga = ds * n[a] + dv * dn[a]
            for b in range(4):
                jac[base + b, base + a] -= n[b] * ga
            jac[iq1, base + a] += ga
        for b in range(4):
            jac[base + b, iq1] += n[b] * ds
        jac[iq1, iq1] -= ds
    for p in range(void_rail.shape[0]):
        r = void_rail[p]
        s = void_sleeper[p]
        pen = u[s] - u[r] - void_gap
        if pen <= 0.0:
            continue
        f = pad_k * pen + pad_c * (v[s] - v[r])
        if f <= 0.0:
            continue
        force[r] += f
        force[s] -= f
        kk = pad_k + pad_c * rate_coef
        jac[r, s] += kk
        jac[r, r] -= kk
        jac[s, s] -= kk
        jac[s, r] += kk
    return total, max_pen, touching


@numba.njit(cache=True, nogil=True)
def friction_outputs(u, v, node_first, n_rail, iq1, x_centre, element_length, n_elements,
                     offset, offset_rate, gap, gap_rate, stiffness, exponent,
                     damping_factor, speed, spin, radius, cos_psi, sin_psi, head_height,
                     mu, slip_scale):
    """Friction force and torque on the wheel (Eqs. 61-66); outputs only.

    Slip at each point in contact (Eqs. 61-63):
    eps = (V - Omega r cos(psi) - u_dot) / V with the rail surface's
    longitudinal velocity u_dot = h (w_dot' + V w''), and mu(eps) =
    mu tanh(eps / eps0) regularises pure rolling.  The angle alpha of
    Eqs. 65-66 between the vertical and the radius is psi.
    """
    n = np.empty(4)
    dn = np.empty(4)
    ddn = np.empty(4)
    fx = 0.0
    my = 0.0
    reach = _rail_bound(u, n_rail, element_length) - u[iq1]
    for k in range(offset.shape[0]):
        if gap[k] >= reach:
            continue
        x = x_centre + offset[k]
        e = min(max(int(x / element_length), 0), n_elements - 1)
        shape_at(x / element_length - e, element_length, n, dn, ddn)
        base = 2 * (e - node_first)
        advect = speed + offset_rate[k]
        w = 0.0
        w_rate = 0.0
        surface_rate = 0.0
        for a in range(4):
            w += n[a] * u[base + a]
            w_rate += n[a] * v[base + a] + advect * dn[a] * u[base + a]
            surface_rate += head_height * (dn[a] * v[base + a]
                                           + speed * ddn[a] * u[base + a])
        pen = w - u[iq1] - gap[k]
        if pen <= 0.0:
            continue
        d = 1.0 + damping_factor * (w_rate - v[iq1] - gap_rate[k])
        if d <= 0.0:
            continue
        f = stiffness[k] * pen ** exponent * d
        slip = (speed - spin * radius[k] * cos_psi[k] - surface_rate) / speed
        mu_k = mu * math.tanh(slip / slip_scale)
        fx -= f * mu_k * cos_psi[k]
        my += f * mu_k * radius[k] + f * radius[k] * sin_psi[k]
    return fx, my
