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

"""Newton-Raphson on the nonlinear set S (Eqs. 69-71), coupled through the contact.

Condensed on S (solver.integrator), Eq. 71 reads

    u_S = (A^-1 b_n)_S + A^-1[S, S] F_nl(u_S),

so Newton-Raphson iterates on the few unknowns u_S only, with the exact
Jacobian I - A^-1[S, S] dF_nl/du_S (this is Eq. 71 restricted to S).  The
forces and their Jacobian are the contact law's (model.contact), on the
window points (model.window) the screening keeps (``screen_window``).

With several wheels, every block of S has its own Newton matrix
I - G_ww J_w: the contact of one wheel does not depend on another's
unknowns, so J is block-diagonal, and the blocks are coupled through G's
off-diagonal blocks (the rail and the vehicle between the wheels).  The
residual is that of the whole set, with every block of G, so a converged
step solves the coupled Eq. 71; the block-diagonal Newton matrix only makes
the iteration converge linearly at the rate of that coupling, which is
small: A^-1 decays within a fraction of a metre at these time steps
(docs/MODEL.md).  One wheel is one block: exactly the single-window step.
"""

import math

import numba

from .sections import SEC_FORCES, SEC_GEOMETRY, SEC_NEWTON, section
from .support import blend_block, blended_reach, support_state, unblend_block
from .windows import block_size, wheel_geometry
from ..model.contact import law_forces
from ..model.window import (candidate_range, rail_reach, screened_points, window_geometry,
                            window_trend)

#: reach margin (m) of the first try of a step's contact screening; a step
#: whose converged rail reach exceeds it is redone with a wider screen.
SCREEN_MARGIN = 3e-5
#: tries of a step's screening (each widens it) before the step fails
SCREEN_TRIES = 8


@numba.njit(cache=True, nogil=True, fastmath={'contract'}, inline='always')
def condense_window(win, m, a5, a6, u_lin, u, v, a, f_nl):
    """Restrict Eq. 71 to S: (A^-1 b_n)_S, the velocity terms, a warm start.

    Fills the Windows ``win``'s lin_s, un_s, vel_const and u_s for the
    first ``m`` unknowns of S, from A^-1 b_n (``u_lin``), the state (u, v,
    a) and the last step's forces ``f_nl``; ``win.g`` holds A^-1[S, S]
    (``set_inverse``), a5 and a6 are the Integrator's.  The first iterate
    is u_S = (A^-1 b_n)_S + A^-1[S, S] F_nl of the last step, the product
    over the unknowns a force acts on (each entry sums them in the same
    order as over all, so the result is the same).
    """
    dofs, g, lin_s, un_s, vel_const, u_s = win.dofs, win.g, win.lin_s, win.un_s, \
        win.vel_const, win.u_s
    for i in range(m):
        lin_s[i] = u_lin[dofs[i]]
        un_s[i] = u[dofs[i]]
        vel_const[i] = -a5 * v[dofs[i]] - a6 * a[dofs[i]]
        u_s[i] = lin_s[i]
    for j in range(m):
        f = f_nl[dofs[j]]
        if f != 0.0:
            for i in range(m):
                u_s[i] += g[i, j] * f


@numba.njit(cache=True, nogil=True, fastmath={'contract'}, inline='always')
def screen_window(model, rows, round_rows, w, screen, xc, beta):
    """Find wheel w's window points that can touch at this screen; Eq. 32's geometry on them.

    ``rows`` and ``round_rows`` are a Windows' geometry and round-rows flags.
    Returns the number of candidates (its WindowGeometry's candidates).
    """
    n_pts = model.psi.shape[0]
    top, lift, tilt = window_trend(model.surface, model.ripple[w], model.window_half,
                                   model.spacing, xc)
    k_lo, k_hi = candidate_range(screen, beta, model.nominal_radius, model.window_half,
                                 model.spacing, n_pts, model.ripple[w], model.flat_zone[w],
                                 model.psi[0], model.psi[n_pts - 1], top, lift, tilt)
    if k_lo > k_hi:
        return 0
    if model.surface.on == 0 and model.flat_zone[w] == 0.0 and model.ripple[w] == 0.0:
        # A round wheel on a smooth rail: its surface over the window does not
        # turn with it, so its rows are filled once (at every point) and each
        # step only picks the candidates, as window_geometry would.
        if round_rows[w] == 0:
            window_geometry(model, w, wheel_geometry(rows, w), math.inf, xc, beta,
                            model.spin, 0, n_pts - 1)
            round_rows[w] = 1
        return screened_points(model.psi, model.cos_psi, model.dips[model.wheel_table[w]],
                               model.nominal_radius, rows.candidates[w], screen, beta, k_lo,
                               k_hi, model.point_stride[w])
    round_rows[w] = 0
    return window_geometry(model, w, wheel_geometry(rows, w), screen, xc, beta, model.spin,
                           k_lo, k_hi)


@numba.njit(cache=True, nogil=True, fastmath={'contract'}, inline='always')
def newton_matrix(g, s0, jac, newton, m):
    """Form I - A^-1[S_w, S_w] dF_nl/du_w, the Newton matrix of Eq. 71 on block w.

    The block starts at ``s0`` in S and has ``m`` unknowns.  Rows of the
    Jacobian that are zero (the rail elements no point touches) are
    skipped; every entry sums the others in order, as the full product.
    """
    for i in range(m):
        for j in range(m):
            newton[i, j] = 0.0
    for k in range(m):
        used = False
        for j in range(m):
            if jac[k, j] != 0.0:
                used = True
                break
        if not used:
            continue
        for i in range(m):
            gik = g[s0 + i, s0 + k]
            for j in range(m):
                newton[i, j] -= gik * jac[k, j]
    for i in range(m):
        newton[i, i] += 1.0


@numba.njit(cache=True, nogil=True, fastmath={'contract'}, inline='always')
def block_forces(law, rows, blocks, n_cand, u_s, v_s, force, jac, contact, w, x_centre,
                 rates, with_jacobian, blend):
    """F_nl and (if asked) its Jacobian on block w, from its wheel's contact and voided pads.

    ``law`` is the model's ContactLaw, ``x_centre`` where wheel w is; the
    arrays are a Windows' (``rows`` its geometry, ``blocks`` = (start,
    node_first, n_rail, n_void, void_r, void_s)), passed one by one because
    an inlined helper given the whole Windows counts a reference per array
    in it (docs/PERFORMANCE.md).  ``blend`` = (s, ds/dt, c_w, scratch u',
    scratch v'): a wheel with s < 1 is on the blended surface of
    solver.support.  Keeps the wheel's contact force, largest penetration
    and points in contact in ``contact[w]``.
    """
    start, node_first, n_rail, n_void, void_r, void_s = blocks
    s0, m = block_size(start, w)
    nr = n_rail[w]
    nv = n_void[w]
    on, s, s_rate, o, o_rate, ub, vb = blend
    if on:
        blend_block(u_s[s0:s0 + m], v_s[s0:s0 + m], nr, s, s_rate, o, o_rate, ub[:m], vb[:m])
        u_w, v_w = ub[:m], vb[:m]
    else:
        u_w, v_w = u_s[s0:s0 + m], v_s[s0:s0 + m]
    total, max_pen, touching = law_forces(
        law, wheel_geometry(rows, w), n_cand[w], u_w, v_w, node_first[w], nr, nr, x_centre,
        void_r[w, :nv], void_s[w, :nv], rates, force[s0:s0 + m], jac[w, :m, :m],
        with_jacobian)
    if on:
        unblend_block(force[s0:s0 + m], jac[w, :m, :m], nr, s, with_jacobian)
    contact[w, 0] = total
    contact[w, 1] = max_pen
    contact[w, 2] = touching


@numba.njit(cache=True, nogil=True, fastmath={'contract'}, inline='always')
def block_reach(u_s, s0, nr, element_length, on, s, o):
    """Return how far block s0's rail reaches into its wheel's circle (window.rail_reach).

    With ``on`` the wheel is on the blended surface of weight s and offset o
    (solver.support).
    """
    reach = rail_reach(u_s[s0:s0 + nr + 1], nr, nr, element_length)
    if on:
        return blended_reach(reach, u_s[s0 + nr], s, o)
    return reach


@numba.njit(cache=True, nogil=True, fastmath={'contract'}, inline='always')
def residual(g, u_s, lin_s, force, resid, m):
    """Minus the residual of Eq. 71 on S into ``resid``; return its largest magnitude.

    r = u_S - (A^-1 b_n)_S - A^-1[S, S] F_nl(u_S); a NaN is kept.  The
    product runs over the unknowns a force acts on, in order.
    """
    for i in range(m):
        resid[i] = u_s[i] - lin_s[i]
    for j in range(m):
        f = force[j]
        if f != 0.0:                   # a NaN too
            for i in range(m):
                resid[i] -= g[i, j] * f
    res_norm = 0.0
    for i in range(m):
        r = resid[i]
        resid[i] = -r
        if not abs(r) <= res_norm:     # a NaN is kept
            res_norm = abs(r)
    return res_norm


@numba.njit(cache=True, nogil=True, fastmath={'contract'}, inline='always')
def widen_screens(u_s, start, n_rail, screen, stale, element_length, on, support, offset):
    """Widen the screen of every window the converged rail reaches beyond; tell if any.

    The arrays are a Windows' (passed one by one: see ``block_forces``);
    ``on``, ``support`` and ``offset``: solver.support's flag, s and o.
    """
    wider = False
    for w in range(screen.shape[0]):
        reach = block_reach(u_s, start[w], n_rail[w], element_length, on, support[w],
                            offset[w])
        if reach > screen[w]:          # a point outside the screen might touch
            screen[w] = reach + 2.0 * SCREEN_MARGIN
            stale[w] = 1
            wider = True
    return wider


@numba.njit(cache=True, nogil=True)
def _solve_dense(a, b, x):
    """Solve a x = b by Gaussian elimination with partial pivoting (a, b destroyed)."""
    m = b.shape[0]
    for c in range(m):
        piv = c
        big = abs(a[c, c])
        for r in range(c + 1, m):
            if abs(a[r, c]) > big:
                big = abs(a[r, c])
                piv = r
        if big == 0.0:
            return False
        if piv != c:
            for j in range(m):
                tmp = a[c, j]
                a[c, j] = a[piv, j]
                a[piv, j] = tmp
            tmp = b[c]
            b[c] = b[piv]
            b[piv] = tmp
        for r in range(c + 1, m):
            f = a[r, c] / a[c, c]
            if f != 0.0:
                for j in range(c, m):
                    a[r, j] -= f * a[c, j]
                b[r] -= f * b[c]
    for r in range(m - 1, -1, -1):
        s = b[r]
        for j in range(r + 1, m):
            s -= a[r, j] * x[j]
        x[r] = s / a[r, r]
    return True


@numba.njit(cache=True, nogil=True, fastmath={'contract'}, inline='always')
def solve_window(model, law, newton_setup, win, m, x_lead, profile):
    """Newton-Raphson on u_S (Eqs. 69-71), widening the contact screening until it holds.

    A screen bounds how far the rail reaches into a wheel's circle: the
    window points beyond it are not looked at (``screen_window``).  Newton
    iterates u_w <- u_w + (I - G_ww J_w)^-1 r_w on each block w with the
    residual r = (A^-1 b_n)_S + G F_nl(u_S) - u_S of the whole set, G =
    A^-1[S, S]; after a correction the next pass first only checks the
    residual and forms the Jacobians J only if another correction is
    needed.  If the converged state reaches beyond a screen the step is
    redone with a wider one.  Returns (converged, iterations, max |residual|);
    ``newton_setup`` is (gamma / (beta dt), tolerance, most iterations);
    each wheel's contact force, largest penetration (with no candidate,
    minus the screen: a bound that says "no contact") and points in contact
    are in ``win.contact``.  (The Newton loop stays in one function: split
    into inlined pieces that took the Windows it ran 10 % slower.  The
    helpers it calls take arrays, the small ContactLaw and the geometry
    rows: numba counts a reference for every array of a tuple handed to an
    inlined helper, docs/PERFORMANCE.md.)
    """
    g, force, resid, u_s, v_s = win.g, win.force, win.resid, win.u_s, win.v_s
    un_s, vel_const, delta = win.un_s, win.vel_const, win.delta
    rows, n_cand, jac, contact = win.geometry, win.n_cand, win.jac, win.contact
    blocks = (win.start, win.node_first, win.n_rail, win.n_void, win.void_r, win.void_s)
    a4, tolerance, max_iterations = newton_setup
    rates = (a4, model.damping_factor, model.pad_c)
    n_w = model.n_wheels
    on, support, offset = model.support_on == 1, win.support, win.support_offset
    if on:
        support_state(model.support_ramp, model.speed, model.axle_offsets, x_lead,
                      model.support_height, model.support_load, model.support_influence,
                      support, win.support_rate, offset, win.support_offset_rate)
    for w in range(n_w):
        win.screen[w] = block_reach(u_s, win.start[w], win.n_rail[w], model.element_length,
                                    on, support[w], offset[w]) + SCREEN_MARGIN
        win.stale[w] = 1
    converged = False
    iterations = 0
    res_norm = 0.0
    for attempt in range(SCREEN_TRIES):
        section(profile, SEC_GEOMETRY)
        for w in range(n_w):
            if win.stale[w]:
                win.n_cand[w] = screen_window(model, rows, win.round_rows, w, win.screen[w],
                                              x_lead - model.axle_offsets[w], win.beta[w])
                win.stale[w] = 0
        section(profile, SEC_NEWTON)
        with_jacobian = True
        while True:
            for i in range(m):
                v_s[i] = a4 * (u_s[i] - un_s[i]) + vel_const[i]
            section(profile, SEC_FORCES)
            for w in range(n_w):
                block_forces(law, rows, blocks, n_cand, u_s, v_s, force, jac, contact, w,
                             x_lead - model.axle_offsets[w], rates, with_jacobian,
                             (on, support[w], win.support_rate[w], offset[w],
                              win.support_offset_rate[w], win.u_blend, win.v_blend))
            section(profile, SEC_NEWTON)
            res_norm = residual(g, u_s, win.lin_s, force, resid, m)
            if not (res_norm == res_norm):  # NaN
                break
            if res_norm <= tolerance:
                converged = True
                break
            if iterations >= max_iterations:
                break
            if not with_jacobian:           # not converged yet: the same u with J
                with_jacobian = True
                continue
            solved = True
            for w in range(n_w):
                s0, mw = block_size(win.start, w)
                newton_matrix(g, s0, win.jac[w], win.newton[w], mw)
                if not _solve_dense(win.newton[w, :mw, :mw], resid[s0:s0 + mw],
                                    delta[s0:s0 + mw]):
                    solved = False
                    break
            if not solved:
                break
            for i in range(m):
                u_s[i] += delta[i]
            iterations += 1
            with_jacobian = False
        if not converged:
            break
        if not widen_screens(u_s, blocks[0], blocks[2], win.screen, win.stale,
                             model.element_length, on, support, offset):
            break
        converged = False
    for w in range(n_w):
        if win.n_cand[w] == 0:
            win.contact[w, 1] = -win.screen[w]
    return converged, iterations, res_norm
