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


@numba.njit(cache=True, nogil=True, fastmath={'contract'}, inline='always')
def window_geometry(table, dips, screen, nominal_radius, psi, sin_psi, cos_psi, beta, spin,
                    kappa, hertz_coef, offset, offset_rate, gap, gap_rate, radius, stiffness,
                    k_lo, k_hi, candidates):
    """Wheel surface over the window at flat angle ``beta``; contact stiffnesses.

    Fills, per window point, the horizontal offset and gap of the wheel
    surface (and their rates; beta decreases at ``spin``), the polar radius,
    and the point stiffness: ``kappa h_k`` (distributed) or, for the
    single-point Hertz model (``hertz_coef`` = 4/3 E_ekv > 0),
    ``hertz_coef sqrt(R_W)`` with R_W the polar radius (Eqs. 37, 39).
    Only points ``k_lo..k_hi`` are looked at (and their neighbours, for the
    weights); ``candidate_range`` says which points can touch.  A point
    whose gap, bounded from below with the coarse ``dips`` table
    (wheel.dip_table), is at least ``screen`` cannot touch: it gets only its
    nominal offset, for its neighbours' weights, and since neighbouring gaps
    differ by far less than the screen margin, no neighbour of a touching
    point is ever treated so.  The others of ``k_lo..k_hi`` are written, in
    order, to ``candidates``; returns their number.  The contact kernels
    visit those only.
    """
    n = psi.shape[0]
    g_lo = max(k_lo - 1, 0)
    g_hi = min(k_hi + 1, n - 1)
    cells = dips.shape[0] - 1
    count = 0
    for kk in range(g_lo, g_hi + 1):
        k = np.uint64(kk)                   # unsigned: no wrap-around checks
        turns = (psi[k] - beta) * (0.5 / math.pi)
        md = dips[np.uint64((turns - math.floor(turns)) * cells)]
        bound = nominal_radius * (1.0 - cos_psi[k]) + min(md, md * cos_psi[k])
        if bound >= screen:
            offset[k] = nominal_radius * sin_psi[k]
            continue
        s, g, s_rate, g_rate, r = surface_point(table, nominal_radius, sin_psi[k],
                                                cos_psi[k], psi[k] - beta, spin)
        offset[k] = s
        gap[k] = g
        offset_rate[k] = s_rate
        gap_rate[k] = g_rate
        radius[k] = r
        if k_lo <= kk <= k_hi:
            candidates[count] = kk
            count += 1
    if hertz_coef > 0.0:
        if count:
            stiffness[0] = hertz_coef * math.sqrt(radius[0])
        return count
    for c in range(count):
        k = candidates[c]
        lo = offset[k - 1] if k > 0 else offset[k]
        hi = offset[k + 1] if k < n - 1 else offset[k]
        stiffness[k] = kappa * 0.5 * (hi - lo)
    return count


@numba.njit(cache=True, nogil=True, inline='always')
def rail_reach(u, n_rail, iq1, element_length):
    """Bound from above how far the rail reaches into the wheel's nominal circle.

    On a Hermite element |N2|, |N4| <= 4/27 L, so w <= max w_i + 0.3 L max|theta_i|;
    L max|theta| is used.  A window point whose gap exceeds max w - q_bg1
    cannot touch.
    """
    top = -1e30
    for i in range(n_rail // 2):
        h = u[2 * i] + abs(u[2 * i + 1]) * element_length
        if h > top:
            top = h
    return top - u[iq1]


@numba.njit(cache=True, nogil=True)
def candidate_range(reach, beta, nominal_radius, window_half, spacing, n_points, ripple,
                    flat_zone, psi_first, psi_last):
    """Window points that can touch when the rail reaches ``reach`` into the circle.

    Off the flat's zone (|theta| > flat_zone) the profile departs from the
    circle by at most ``ripple``, so a point can touch only where the circle's
    own gap R0 (1 - cos psi) < reach + ripple: a band around the centre.  The
    flat's zone, where it crosses the window, is always included.  Point k
    sits at s = -window_half + k spacing.  Returns (k_lo, k_hi), empty when
    k_lo > k_hi.
    """
    if n_points == 1:
        return 0, 0
    k_lo = n_points
    k_hi = -1
    depth = reach + ripple
    if depth > 0.0:
        c = 1.0 - depth / nominal_radius
        s_max = nominal_radius * math.sqrt(max(1.0 - c * c, 0.0)) if c > 0.0 \
            else nominal_radius
        k_lo = max(int(math.floor((window_half - s_max) / spacing)) - 1, 0)
        k_hi = min(int(math.ceil((window_half + s_max) / spacing)) + 1, n_points - 1)
    if flat_zone > 0.0:
        centre = beta - 2.0 * math.pi * math.floor((beta + math.pi) / (2.0 * math.pi))
        lo = max(centre - flat_zone, psi_first)
        hi = min(centre + flat_zone, psi_last)
        if lo <= hi:
            f_lo = int(math.floor((window_half + nominal_radius * math.sin(lo)) / spacing))
            f_hi = int(math.ceil((window_half + nominal_radius * math.sin(hi)) / spacing))
            k_lo = min(k_lo, max(f_lo - 1, 0))
            k_hi = max(k_hi, min(f_hi + 1, n_points - 1))
    return k_lo, k_hi


@numba.njit(cache=True, nogil=True, fastmath={'contract'}, inline='always')
def nonlinear_forces(model, u, v, node_first, n_rail, iq1, x_centre, offset, offset_rate,
                     gap, gap_rate, stiffness, damping_factor, rate_coef, pad_c, void_rail,
                     void_sleeper, force, jac, candidates, n_candidates, jacobian=True):
    """Nonlinear forces on the local unknowns and their Jacobian.

    ``u``, ``v``: local displacements and velocities (the first ``n_rail``
    are the rail unknowns from node ``node_first`` on); ``rate_coef`` is
    d(velocity)/d(displacement) of the integrator (gamma / (beta dt) for
    Newmark, 0 for statics); ``damping_factor`` is 3/4 (1 - e^2) / delta_max
    (0 disables Eq. 40); ``pad_c`` the voided pads' damping (0 for statics).
    Fills ``force`` and, if ``jacobian``, ``jac`` = d force / d u (a
    Newton iteration that only checks its residual skips it).  Only the
    window points ``candidates[:n_candidates]`` (window_geometry) are visited.

    On an element w, w_dot and w' are polynomials in xi, and the point
    contributions enter the element's forces and Jacobian only through the
    moments sum f xi^p, sum ds xi^p, sum dv xi^p, combined at the end of the
    element with the shape-function product tables (rail.shape_polynomials).

    Returns (normal contact force, largest penetration, points in contact).
    """
    m = u.shape[0]
    for i in range(m):
        force[i] = 0.0
    if jacobian:
        for i in range(m):
            for j in range(m):
                jac[i, j] = 0.0
    le = model.element_length
    inv_le = 1.0 / le
    speed = model.speed
    exponent = model.exponent
    pn = model.poly_n
    pdn = model.poly_dn
    total = 0.0
    max_pen = -1e30
    touching = 0
    q1 = u[iq1]
    vq1 = v[iq1]
    reach = rail_reach(u, n_rail, iq1, le)
    e_cur = -1
    base = 0
    c0 = c1 = c2 = c3 = 0.0         # w(xi)
    v0 = v1 = v2 = v3 = 0.0         # w_dot(xi)
    s0 = s1 = s2 = 0.0              # w'(xi)
    mf0 = mf1 = mf2 = mf3 = 0.0
    md0 = md1 = md2 = md3 = md4 = md5 = md6 = 0.0
    mv0 = mv1 = mv2 = mv3 = mv4 = mv5 = 0.0
    for c in range(n_candidates + 1):
        last = c == n_candidates
        if not last:
            k = candidates[c]
            if gap[k] >= reach:
                if reach - gap[k] > max_pen:
                    max_pen = reach - gap[k]
                continue
            xu = (x_centre + offset[k]) * inv_le
            e = min(max(int(xu), 0), model.n_elements - 1)
        else:
            e = -2
        if e != e_cur:
            if e_cur >= 0 and (md0 != 0.0 or mf0 != 0.0):
                _add_element(model, base, iq1, force, jac, mf0, mf1, mf2, mf3,
                             md0, md1, md2, md3, md4, md5, md6,
                             mv0, mv1, mv2, mv3, mv4, mv5, jacobian)
            if last:
                break
            e_cur = e
            base = 2 * (e - node_first)
            c0, c1, c2, c3, v0, v1, v2, v3 = _element_cubics(pn, u, v, base)
            s0 = s1 = s2 = 0.0
            for a in range(4):
                ua = u[base + a]
                s0 += pdn[a, 0] * ua
                s1 += pdn[a, 1] * ua
                s2 += pdn[a, 2] * ua
            mf0 = mf1 = mf2 = mf3 = 0.0
            md0 = md1 = md2 = md3 = md4 = md5 = md6 = 0.0
            mv0 = mv1 = mv2 = mv3 = mv4 = mv5 = 0.0
        xi = xu - e
        pen = ((c3 * xi + c2) * xi + c1) * xi + c0 - q1 - gap[k]
        if pen > max_pen:
            max_pen = pen
        if pen <= 0.0:
            continue
        touching += 1
        advect = speed + offset_rate[k]
        w_rate = ((v3 * xi + v2) * xi + v1) * xi + v0 + advect * ((s2 * xi + s1) * xi + s0)
        d = 1.0 + damping_factor * (w_rate - vq1 - gap_rate[k])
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
        x2 = xi * xi
        x3 = x2 * xi
        mf0 += f
        mf1 += f * xi
        mf2 += f * x2
        mf3 += f * x3
        if not jacobian:
            continue
        # df/du = (slope D + elastic c_e rate_coef) B + elastic c_e advect B'
        ds = slope * d + elastic * damping_factor * rate_coef
        dv = elastic * damping_factor * advect
        x4 = x2 * x2
        x5 = x4 * xi
        x6 = x3 * x3
        md0 += ds
        md1 += ds * xi
        md2 += ds * x2
        md3 += ds * x3
        md4 += ds * x4
        md5 += ds * x5
        md6 += ds * x6
        mv0 += dv
        mv1 += dv * xi
        mv2 += dv * x2
        mv3 += dv * x3
        mv4 += dv * x4
        mv5 += dv * x5
    for p in range(void_rail.shape[0]):
        r = void_rail[p]
        s = void_sleeper[p]
        pen = u[s] - u[r] - model.void_gap
        if pen <= 0.0:
            continue
        f = model.pad_k * pen + pad_c * (v[s] - v[r])
        if f <= 0.0:
            continue
        force[r] += f
        force[s] -= f
        if not jacobian:
            continue
        kk = model.pad_k + pad_c * rate_coef
        jac[r, s] += kk
        jac[r, r] -= kk
        jac[s, s] -= kk
        jac[s, r] += kk
    return total, max_pen, touching


@numba.njit(cache=True, nogil=True, inline='always')
def _add_element(model, base, iq1, force, jac, mf0, mf1, mf2, mf3, md0, md1, md2, md3,
                 md4, md5, md6, mv0, mv1, mv2, mv3, mv4, mv5, jacobian):
    """Add one element's contact moments to the forces and (if asked) the Jacobian.

    F_a = -sum f N_a; J_ba = -sum N_b (ds N_a + dv N_a'); the m_bg1 row and
    column follow from B = [N, -1] (Eqs. 49-50, 55-57).
    """
    pn = model.poly_n
    pdn = model.poly_dn
    nn = model.poly_nn
    ndn = model.poly_ndn
    md = (md0, md1, md2, md3, md4, md5, md6)
    mv = (mv0, mv1, mv2, mv3, mv4, mv5, 0.0)
    for a in range(4):
        fa = pn[a, 0] * mf0 + pn[a, 1] * mf1 + pn[a, 2] * mf2 + pn[a, 3] * mf3
        force[base + a] -= fa
    force[iq1] += mf0
    if not jacobian:
        return
    for a in range(4):
        ga = 0.0                       # sum ds N_a + dv N_a'
        for p in range(4):
            ga += pn[a, p] * md[p] + pdn[a, p] * mv[p]
        jac[iq1, base + a] += ga
        hb = 0.0                       # sum N_a ds
        for p in range(4):
            hb += pn[a, p] * md[p]
        jac[base + a, iq1] += hb
        for b in range(4):
            s = 0.0
            for p in range(7):
                s += nn[b, a, p] * md[p] + ndn[b, a, p] * mv[p]
            jac[base + b, base + a] -= s
    jac[iq1, iq1] -= md0


@numba.njit(cache=True, nogil=True, fastmath={'contract'}, inline='always')
def friction_outputs(poly_n, u, v, node_first, n_rail, iq1, x_centre, element_length,
                     n_elements, offset, offset_rate, gap, gap_rate, stiffness, exponent,
                     damping_factor, speed, spin, radius, cos_psi, sin_psi, head_height,
                     mu, slip_scale, candidates, n_candidates):
    """Friction force and torque on the wheel (Eqs. 61-66); outputs only.

    Slip at each point in contact (Eqs. 61-63):
    eps = (V - Omega r cos(psi) - u_dot) / V with the rail surface's
    longitudinal velocity u_dot = h (w_dot' + V w''), and mu(eps) =
    mu tanh(eps / eps0) regularises pure rolling.  The angle alpha of
    Eqs. 65-66 between the vertical and the radius is psi.  As in
    ``nonlinear_forces``, w and w_dot are cubics in xi on each element
    (``poly_n``: rail.shape_polynomials), evaluated point by point.
    """
    inv_le = 1.0 / element_length
    inv_le2 = inv_le * inv_le
    fx = 0.0
    my = 0.0
    q1 = u[iq1]
    vq1 = v[iq1]
    reach = rail_reach(u, n_rail, iq1, element_length)
    e_cur = -1
    c0 = c1 = c2 = c3 = 0.0         # w(xi)
    d0 = d1 = d2 = d3 = 0.0         # w_dot(xi)
    for c in range(n_candidates):
        k = candidates[c]
        if gap[k] >= reach:
            continue
        xu = (x_centre + offset[k]) * inv_le
        e = min(max(int(xu), 0), n_elements - 1)
        if e != e_cur:
            e_cur = e
            base = 2 * (e - node_first)
            c0, c1, c2, c3, d0, d1, d2, d3 = _element_cubics(poly_n, u, v, base)
        xi = xu - e
        pen = ((c3 * xi + c2) * xi + c1) * xi + c0 - q1 - gap[k]
        if pen <= 0.0:
            continue
        slope = ((3.0 * c3 * xi + 2.0 * c2) * xi + c1) * inv_le            # w'
        curvature = (6.0 * c3 * xi + 2.0 * c2) * inv_le2                     # w''
        w_dot = ((d3 * xi + d2) * xi + d1) * xi + d0
        slope_dot = ((3.0 * d3 * xi + 2.0 * d2) * xi + d1) * inv_le          # w_dot'
        w_rate = w_dot + (speed + offset_rate[k]) * slope
        d = 1.0 + damping_factor * (w_rate - vq1 - gap_rate[k])
        if d <= 0.0:
            continue
        elastic = stiffness[k] * pen if exponent == 1.0 else stiffness[k] * pen ** exponent
        f = elastic * d
        slip = (speed - spin * radius[k] * cos_psi[k]
                - head_height * (slope_dot + speed * curvature)) / speed
        mu_k = mu * _tanh(slip / slip_scale)
        fx -= f * mu_k * cos_psi[k]
        my += f * mu_k * radius[k] + f * radius[k] * sin_psi[k]
    return fx, my


@numba.njit(cache=True, nogil=True, fastmath={'contract'}, inline='always')
def _element_cubics(poly_n, u, v, base):
    """Return the coefficients in xi of w and w_dot on the element starting at ``base``."""
    c0 = c1 = c2 = c3 = 0.0
    d0 = d1 = d2 = d3 = 0.0
    for a in range(4):
        ua = u[base + a]
        va = v[base + a]
        c0 += poly_n[a, 0] * ua
        c1 += poly_n[a, 1] * ua
        c2 += poly_n[a, 2] * ua
        c3 += poly_n[a, 3] * ua
        d0 += poly_n[a, 0] * va
        d1 += poly_n[a, 1] * va
        d2 += poly_n[a, 2] * va
        d3 += poly_n[a, 3] * va
    return c0, c1, c2, c3, d0, d1, d2, d3


@numba.njit(cache=True, nogil=True, inline='always')
def _tanh(x):
    """tanh(x) from expm1, exact to rounding and faster than libm's tanh."""
    e = math.expm1(-2.0 * abs(x))
    return math.copysign(-e / (e + 2.0), x)
