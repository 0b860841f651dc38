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

"""Newmark integration with Newton-Raphson on the nonlinear forces (Eqs. 68-71).

With beta = 1/4, gamma = 1/2 the step equation (Eq. 71) is

    A u_{n+1} = b_n + F_nl(u_{n+1}),   A = K + gamma/(beta dt) C + 1/(beta dt^2) M,

where ``b_n`` collects the weights and the Newmark predictor terms.  The
nonlinear forces act only on a small set S of unknowns: the rail unknowns
under the contact window, m_bg1, and the pads of voided sleepers.  Since A
is constant (factored once by substructures: solver.substructure), the
step is solved by condensation:

    u = A^-1 b_n + A^-1 P_S F_nl(u_S),

so Newton-Raphson iterates on the few unknowns u_S only, with the exact
Jacobian I - A^-1[S, S] dF_nl/du_S (this is Eq. 71 restricted to S).  The
entries of A^-1[S, S] are tabulated once (a band about the rail's diagonal,
the voided pads' columns and the vehicle's block: memory linear in the
track's length), and the full update is a second solve whose right-hand
side, the converged forces, is zero behind the wheel.  Every step ends
with a residual check; a step that does not converge stops the kernel
with a status the caller turns into an error.
"""

import math
from typing import NamedTuple

import numba
import numpy as np
import scipy.sparse as sp

from .fpenv import flush_subnormals, restore_fp_control
from .substructure import solve, solve_work, substructure, Substructure
from .record import n_columns
from ..model.compiled import Model
from ..model.contact import (candidate_range, friction_outputs, nonlinear_forces, rail_reach,
                             window_geometry)
from ..model.rail import shape_at

BETA = 0.25
GAMMA = 0.5

STATUS_OK = 0
STATUS_NEWTON_FAILED = 1
STATUS_NOT_FINITE = 2


class Integrator(NamedTuple):
    """Time-step dependent constants: Newmark coefficients and the factor of A."""

    dt: float
    a1: float        # 1 / (beta dt^2)
    a2: float        # 1 / (beta dt)
    a3: float        # 1 / (2 beta) - 1
    a4: float        # gamma / (beta dt)
    a5: float        # gamma / beta - 1
    a6: float        # dt (gamma / (2 beta) - 1)
    tolerance: float
    max_iterations: int
    sub: Substructure        # the factor of A (solver.substructure)
    inv_band: np.ndarray     # (rail unknowns, 2 h + 1): A^-1[g, g - h + k] on the rail
    inv_void: np.ndarray     # (voided pads' unknowns, n): their columns of A^-1
    void_index: np.ndarray   # global unknown -> row of inv_void, or -1
    inv_vehicle: np.ndarray  # (4, 4): the vehicle's block of A^-1


class State(NamedTuple):
    """Mutable state of one passage (arrays are updated in place)."""

    u: np.ndarray
    v: np.ndarray
    a: np.ndarray
    f_nl: np.ndarray         # nonlinear forces of the last step (warm start)
    clock: np.ndarray        # [t, x_start, beta_start, steps]
    status: np.ndarray       # [code, t, residual, iterations]


def csr(model: Model, name: str) -> sp.csr_matrix:
    """One of the model's matrices ('mass', 'damp', 'stiff') as scipy CSR."""
    n = model.n_dofs
    return sp.csr_matrix((getattr(model, name + '_data'), getattr(model, name + '_indices'),
                          getattr(model, name + '_indptr')), shape=(n, n))


def newmark_matrix(model: Model, dt: float) -> sp.csr_matrix:
    """Assemble A of Eq. 71 without the nonlinear tangent terms."""
    return (csr(model, 'stiff') + GAMMA / (BETA * dt) * csr(model, 'damp')
            + 1.0 / (BETA * dt * dt) * csr(model, 'mass')).tocsr()


@numba.njit(cache=True, nogil=True)
def window_rail_unknowns(model):
    """Bound the number of rail unknowns under the window (window_unknowns)."""
    return 2 * (int(2.0 * model.window_half / model.element_length) + 4)


@numba.njit(cache=True, nogil=True)
def window_capacity(model):
    """Largest number of unknowns the nonlinear set S can have."""
    return min(window_rail_unknowns(model) + 1 + 2 * model.void_rail.shape[0], model.n_dofs)


def make_integrator(model: Model, dt: float, tolerance: float,
                    max_iterations: int) -> Integrator:
    """Factor A once and tabulate the entries of A^-1 that S can need."""
    a = newmark_matrix(model, dt)
    sub = substructure(a, model.bay_first, model.n_interior, model.bay_ends,
                       list(model.separator_blocks),
                       np.arange(model.first_vehicle, model.n_dofs))
    n = model.n_dofs
    n_rail = 2 * model.n_nodes
    half = min(window_rail_unknowns(model), n_rail - 1)    # S's rail pairs lie within it
    band = np.zeros((n_rail, 2 * half + 1))
    _inverse_band(sub, n, half, model.n_elements // max(sub.n_bays, 1), band)
    voided = np.unique(np.concatenate([model.void_rail, model.void_sleeper]))
    inv_void = np.zeros((voided.size, n))
    work = solve_work(sub)
    unit = np.zeros(n)
    for k, g in enumerate(voided):                  # A is symmetric: rows = columns
        unit[g] = 1.0
        solve(sub, unit, inv_void[k], work, 0, sub.n_bays - 1, 0, sub.n_bays, 0, sub.n_bays)
        unit[g] = 0.0
    void_index = np.full(n, -1, dtype=np.int64)
    void_index[voided] = np.arange(voided.size)
    return Integrator(
        dt=dt, a1=1.0 / (BETA * dt * dt), a2=1.0 / (BETA * dt),
        a3=1.0 / (2.0 * BETA) - 1.0, a4=GAMMA / (BETA * dt), a5=GAMMA / BETA - 1.0,
        a6=dt * (GAMMA / (2.0 * BETA) - 1.0), tolerance=tolerance,
        max_iterations=max_iterations, sub=sub, inv_band=band, inv_void=inv_void,
        void_index=void_index, inv_vehicle=sub.vehicle_inv)


@numba.njit(cache=True, nogil=True)
def _inverse_band(sub, n, half, epb, band):
    """Fill ``band[g, k] = A^-1[g, g - half + k]`` for the rail unknowns g.

    Column g is the response to a unit load at g; only ``half`` unknowns on
    either side are kept, so each solve writes just the sleepers around g:
    the whole band costs time linear in the track's length.
    """
    n_rail = band.shape[0]
    work = solve_work(sub)
    unit = np.zeros(n)
    out = np.zeros(n)
    reach = half // (2 * epb) + 2           # sleepers on either side that cover the band
    for g in range(n_rail):
        node = g // 2
        bay = min(node // epb, sub.n_bays - 1)
        if node % epb == 0:                 # above a sleeper: a separator
            bays, sleeper = (1, 0), node // epb
            sleepers = (sleeper, sleeper)
            kept = (sleeper - reach, sleeper + reach)
        else:
            bays, sleepers, kept = (bay, bay), (1, 0), (bay - reach, bay + 1 + reach)
        unit[g] = 1.0
        solve(sub, unit, out, work, bays[0], bays[1], sleepers[0], sleepers[1], kept[0],
              kept[1])
        unit[g] = 0.0
        for k in range(2 * half + 1):
            h = g - half + k
            if 0 <= h < n_rail:
                band[g, k] = out[h]


@numba.njit(cache=True, nogil=True, inline='always')
def window_inverse(inv_band, inv_void, void_index, inv_vehicle, first_vehicle, dofs, m, g):
    """Fill g[:m, :m] with A^-1[S, S] for the nonlinear set S = dofs[:m].

    The tables are an Integrator's.  Track and vehicle are not coupled in A,
    so their mixed entries are zero; rail pairs in one window lie within the
    tabulated band.
    """
    half = (inv_band.shape[1] - 1) // 2
    for i in range(m):
        gi = dofs[i]
        ki = void_index[gi]
        for j in range(m):
            gj = dofs[j]
            kj = void_index[gj]
            if kj >= 0:
                g[i, j] = inv_void[kj, gi]
            elif ki >= 0:
                g[i, j] = inv_void[ki, gj]
            elif gi >= first_vehicle or gj >= first_vehicle:
                if gi >= first_vehicle and gj >= first_vehicle:
                    g[i, j] = inv_vehicle[gi - first_vehicle, gj - first_vehicle]
                else:
                    g[i, j] = 0.0
            else:
                g[i, j] = inv_band[gi, gj - gi + half]


def new_state(model: Model, u, x_start: float, beta_start: float) -> State:
    """Make a state at rest in displacement ``u`` (zero accelerations: equilibrium)."""
    n = model.n_dofs
    return State(u=np.array(u, dtype=float), v=np.zeros(n), a=np.zeros(n),
                 f_nl=np.zeros(n), clock=np.array([0.0, x_start, beta_start, 0.0]),
                 status=np.zeros(4))


@numba.njit(cache=True, nogil=True, fastmath={'contract'}, inline='always')
def newmark_rhs(rail_element_mass, n_nodes, point_mass, c_rows, c_cols, c_data, load, p, q,
                out):
    """Form the right-hand side b_n = load + M p + C q of Eq. 71 in ``out``.

    M is the rail's consistent mass (every element has the same 4x4 M_e of
    Eq. 8, so a rail node's two rows are one stencil over its neighbours)
    plus the lumped masses; C is sparse (pads, ballast, vehicle and any
    Rayleigh damping of the rail), given by its nonempty rows ``c_rows``
    with their ``c_cols`` and ``c_data`` padded to one width.
    """
    for g in range(out.shape[0]):
        out[g] = load[g] + point_mass[g] * p[g]
    me = rail_element_mass
    for i in range(2):                       # the end nodes: one element each
        out[i] += me[i, 0] * p[0] + me[i, 1] * p[1] + me[i, 2] * p[2] + me[i, 3] * p[3]
        g = 2 * (n_nodes - 2)
        out[g + 2 + i] += (me[2 + i, 0] * p[g] + me[2 + i, 1] * p[g + 1]
                           + me[2 + i, 2] * p[g + 2] + me[2 + i, 3] * p[g + 3])
    w0, w1, w2 = me[2, 0], me[2, 1], me[2, 2] + me[0, 0]
    w3, w4, w5 = me[2, 3] + me[0, 1], me[0, 2], me[0, 3]
    t0, t1, t2 = me[3, 0], me[3, 1], me[3, 2] + me[1, 0]
    t3, t4, t5 = me[3, 3] + me[1, 1], me[1, 2], me[1, 3]
    for node in range(1, n_nodes - 1):       # the elements on both sides
        g = 2 * node
        out[g] += (w0 * p[g - 2] + w1 * p[g - 1] + w2 * p[g] + w3 * p[g + 1]
                   + w4 * p[g + 2] + w5 * p[g + 3])
        out[g + 1] += (t0 * p[g - 2] + t1 * p[g - 1] + t2 * p[g] + t3 * p[g + 1]
                       + t4 * p[g + 2] + t5 * p[g + 3])
    width = c_cols.shape[1]
    for r in range(c_rows.shape[0]):
        s = 0.0
        for k in range(width):
            s += c_data[r, k] * q[c_cols[r, k]]
        out[c_rows[r]] += s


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


@numba.njit(cache=True, nogil=True, inline='always')
def window_unknowns(model, x_centre, dofs, void_r, void_s):
    """Fill ``dofs`` with the nonlinear set S at wheel position ``x_centre``.

    Also fills the local rail and sleeper index of each voided pad.  Returns
    (m, first rail node, local index of m_bg1 = the number of rail unknowns).
    """
    le = model.element_length
    e_lo = min(max(int((x_centre - model.window_half) / le), 0), model.n_elements - 1)
    e_hi = min(max(int((x_centre + model.window_half) / le), 0), model.n_elements - 1)
    node_first = e_lo
    n_rail = 2 * (e_hi + 2 - e_lo)
    for i in range(n_rail):
        dofs[i] = 2 * node_first + i
    iq1 = n_rail
    dofs[iq1] = model.iq1
    m = n_rail + 1
    for p in range(model.void_rail.shape[0]):
        g = model.void_rail[p]
        if 2 * node_first <= g < 2 * node_first + n_rail:
            void_r[p] = g - 2 * node_first
        else:
            dofs[m] = g
            void_r[p] = m
            m += 1
        dofs[m] = model.void_sleeper[p]
        void_s[p] = m
        m += 1
    return m, node_first, iq1


def window_set(model: Model, x_centre: float):
    """Return (S as global unknowns, first rail node, local m_bg1, voided rail, voided sleeper).

    The Python face of ``window_unknowns``, for the static solver and checks.
    """
    dofs = np.empty(model.n_dofs, dtype=np.int64)
    void_r = np.empty(model.void_rail.shape[0], dtype=np.int64)
    void_s = np.empty(model.void_rail.shape[0], dtype=np.int64)
    m, node_first, iq1 = window_unknowns(model, x_centre, dofs, void_r, void_s)
    return dofs[:m].copy(), node_first, iq1, void_r, void_s


#: reach margin (m) of the first try of a step's contact screening; a step
#: whose converged rail reach exceeds it is redone with a wider screen.
SCREEN_MARGIN = 3e-5


@numba.njit(cache=True, nogil=True, fastmath={'contract'})
def advance(model, integ, state, n_steps, x_end, record_every, record_phase, out):
    """Advance ``state`` by up to ``n_steps`` Newmark steps.

    Writes one record row for every step whose count since the start of the
    passage plus ``record_phase`` is a multiple of ``record_every`` (1: every
    step; the phase lets a caller keep a grid across passages); the outputs
    that only the record needs (friction, pad forces) are computed on those
    steps only.  Stops early when the wheel centre reaches ``x_end`` or a
    step fails (``state.status[0]`` then says why).  Returns (steps done,
    rows written).  ``# [profile]`` comments mark the sections that
    tools/profile_step.py times.  Subnormal numbers are flushed to zero
    while it runs (solver.fpenv).
    """
    saved_fp = flush_subnormals()
    n = model.n_dofs
    dt = integ.dt
    n_pts = model.psi.shape[0]
    offset = np.zeros(n_pts)
    offset_rate = np.zeros(n_pts)
    gap = np.zeros(n_pts)
    gap_rate = np.zeros(n_pts)
    radius = np.zeros(n_pts)
    stiffness = np.zeros(n_pts)
    cand = np.zeros(n_pts, dtype=np.int64)      # the window points that can touch
    n_void = model.void_rail.shape[0]
    max_m = window_capacity(model)
    dofs = np.empty(max_m, dtype=np.int64)
    void_r = np.empty(n_void, dtype=np.int64)
    void_s = np.empty(n_void, dtype=np.int64)
    u_lin = np.empty(n)
    rhs = np.empty(n)
    pvec = np.empty(n)
    qvec = np.empty(n)
    corr = np.empty(n)
    f_rhs = np.zeros(n)             # the converged forces, zero off S
    sub = integ.sub
    work = solve_work(sub)
    n_bays = sub.n_bays
    epb = model.n_elements // max(n_bays, 1)
    g = np.empty((max_m, max_m))
    jac = np.empty((max_m, max_m))
    newton = np.empty((max_m, max_m))
    u_s = np.empty(max_m)
    v_s = np.empty(max_m)
    lin_s = np.empty(max_m)
    un_s = np.empty(max_m)
    vel_const = np.empty(max_m)
    force = np.empty(max_m)
    resid = np.empty(max_m)
    delta = np.empty(max_m)
    sh = np.empty(4)
    dsh = np.empty(4)
    ddsh = np.empty(4)
    dofs_prev = np.empty(max_m, dtype=np.int64)    # S of the last step: f_nl lives there
    m_prev, _, _ = window_unknowns(model, state.clock[1] + model.speed * state.clock[0],
                                   dofs_prev, void_r, void_s)
    u, v, a = state.u, state.v, state.a
    for i in range(n):              # the Newmark predictor terms (the update keeps them)
        pvec[i] = integ.a1 * u[i] + integ.a2 * v[i] + integ.a3 * a[i]
        qvec[i] = integ.a4 * u[i] + integ.a5 * v[i] + integ.a6 * a[i]
    ns = model.n_sleepers
    width = out.shape[1]
    done = 0
    rows = 0
    for step in range(n_steps):
        t = state.clock[0] + dt
        xc = state.clock[1] + model.speed * t
        if xc > x_end + 1e-12:
            break
        beta = state.clock[2] - model.spin * t
        # [profile] window
        m, node_first, iq1 = window_unknowns(model, xc, dofs, void_r, void_s)

        # u_lin = A^-1 b_n, b_n = weights + Newmark predictor (Eq. 71, with p, q of
        # the last step's update)
        # [profile] right-hand side b_n
        newmark_rhs(model.rail_element_mass, model.n_nodes, model.point_mass,
                    model.damp_rows, model.damp_row_cols, model.damp_row_data, model.load,
                    pvec, qvec, rhs)
        # [profile] solve A^-1 b_n
        solve(sub, rhs, u_lin, work, 0, n_bays - 1, 0, ns - 1, 0, ns - 1)

        # condensed Newton-Raphson on S, warm-started from the last step's forces
        # [profile] Newton: set-up and linear algebra
        window_inverse(integ.inv_band, integ.inv_void, integ.void_index, integ.inv_vehicle,
                       model.first_vehicle, dofs, m, g)
        for i in range(m):
            lin_s[i] = u_lin[dofs[i]]
            un_s[i] = u[dofs[i]]
            vel_const[i] = -integ.a5 * v[dofs[i]] - integ.a6 * a[dofs[i]]
        for i in range(m):
            s = lin_s[i]
            for j in range(m):
                s += g[i, j] * state.f_nl[dofs[j]]
            u_s[i] = s
        screen = rail_reach(u_s, iq1, iq1, model.element_length) + SCREEN_MARGIN
        converged = False
        iterations = 0
        res_norm = 0.0
        total = 0.0
        max_pen = 0.0
        touching = 0
        k_lo = 0
        k_hi = -1
        n_cand = 0
        for attempt in range(8):
            k_lo, k_hi = candidate_range(screen, beta, model.nominal_radius,
                                         model.window_half, model.spacing, n_pts,
                                         model.ripple, model.flat_zone, model.psi[0],
                                         model.psi[n_pts - 1])
            # [profile] window geometry and screening
            n_cand = 0
            if k_lo <= k_hi:
                n_cand = window_geometry(
                    model.table, model.dips, screen, model.nominal_radius, model.psi,
                    model.sin_psi, model.cos_psi, beta, model.spin, model.kappa,
                    model.hertz_coef, offset, offset_rate, gap, gap_rate, radius, stiffness,
                    k_lo, k_hi, cand)
            with_jacobian = True    # after a Newton update, first only check the residual
            while True:
                for i in range(m):
                    v_s[i] = integ.a4 * (u_s[i] - un_s[i]) + vel_const[i]
                # [profile] contact forces (and Jacobian)
                total, max_pen, touching = nonlinear_forces(
                    model, u_s[:m], v_s[:m], node_first, iq1, iq1, xc, offset,
                    offset_rate, gap, gap_rate, stiffness, model.damping_factor, integ.a4,
                    model.pad_c, void_r, void_s, force[:m], jac[:m, :m], cand, n_cand,
                    with_jacobian)
                # [profile] Newton: set-up and linear algebra
                res_norm = 0.0
                for i in range(m):
                    r = u_s[i] - lin_s[i]
                    for j in range(m):
                        r -= g[i, j] * force[j]
                    resid[i] = -r
                    if not abs(r) <= res_norm:     # a NaN is kept
                        res_norm = abs(r)
                if not (res_norm == res_norm):      # NaN
                    break
                if res_norm <= integ.tolerance:
                    converged = True
                    break
                if iterations >= integ.max_iterations:
                    break
                if not with_jacobian:       # not converged yet: the same u with J
                    with_jacobian = True
                    continue
                for i in range(m):
                    for j in range(m):
                        r = 0.0
                        for k in range(m):
                            r -= g[i, k] * jac[k, j]
                        newton[i, j] = r
                    newton[i, i] += 1.0
                if not _solve_dense(newton[:m, :m], resid[:m], delta[:m]):
                    break
                for i in range(m):
                    u_s[i] += delta[i]
                iterations += 1
                with_jacobian = False
            if not converged:
                break
            reach = rail_reach(u_s, iq1, iq1, model.element_length)
            if reach <= screen:            # no point outside the screen can touch
                break
            screen = reach + 2.0 * SCREEN_MARGIN
            converged = False
        if not converged:
            state.status[0] = (STATUS_NEWTON_FAILED if res_norm == res_norm
                               else STATUS_NOT_FINITE)
            state.status[1] = t
            state.status[2] = res_norm
            state.status[3] = iterations
            break

        # full update u = u_lin + A^-1 P_S F and Newmark velocities/accelerations
        for i in range(m_prev):
            state.f_nl[dofs_prev[i]] = 0.0
        bay_lo = n_bays             # where the forces are: the update's solve
        bay_hi = -1
        sleeper_lo = ns
        sleeper_hi = -1
        any_force = False
        for j in range(m):
            g_j = dofs[j]
            state.f_nl[g_j] = force[j]
            dofs_prev[j] = g_j
            if force[j] != 0.0:
                any_force = True
                f_rhs[g_j] = force[j]
                if g_j < 2 * model.n_nodes:             # rail
                    node = g_j // 2
                    if node % epb == 0:                 # above a sleeper
                        sleeper_lo = min(sleeper_lo, node // epb)
                        sleeper_hi = max(sleeper_hi, node // epb)
                    else:
                        bay_lo = min(bay_lo, node // epb)
                        bay_hi = max(bay_hi, node // epb)
                elif g_j < model.first_vehicle:         # a voided pad's sleeper
                    sleeper = (g_j - 2 * model.n_nodes) // 4
                    sleeper_lo = min(sleeper_lo, sleeper)
                    sleeper_hi = max(sleeper_hi, sleeper)
        m_prev = m
        # [profile] solve A^-1 P_S F
        if any_force:
            solve(sub, f_rhs, corr, work, bay_lo, bay_hi, sleeper_lo, sleeper_hi, 0, ns - 1)
            for j in range(m):
                f_rhs[dofs[j]] = 0.0
        else:
            for i in range(n):
                corr[i] = 0.0
        # [profile] Newmark update
        not_finite = 0              # x - x is 0 unless x is NaN or inf (an integer sum
        for i in range(n):          # vectorises; a float sum must keep its order)
            u_new = u_lin[i] + corr[i]
            a_new = integ.a1 * (u_new - u[i]) - integ.a2 * v[i] - integ.a3 * a[i]
            v_new = v[i] + dt * ((1.0 - GAMMA) * a[i] + GAMMA * a_new)
            a[i] = a_new
            u[i] = u_new
            v[i] = v_new
            pvec[i] = integ.a1 * u_new + integ.a2 * v_new + integ.a3 * a_new  # next step's
            qvec[i] = integ.a4 * u_new + integ.a5 * v_new + integ.a6 * a_new  # predictor
            not_finite += (a_new - a_new) != 0.0
        if not_finite:              # the state is lost; the clock stays at the last good step
            state.status[0] = STATUS_NOT_FINITE
            state.status[1] = t
            break
        state.clock[0] = t
        state.clock[3] += 1.0

        done += 1
        if (int(state.clock[3]) + record_phase) % record_every != 0:
            continue

        # record: the virtual sensors of this step
        # [profile] friction (recorded steps)
        for i in range(m):
            u_s[i] = u[dofs[i]]
            v_s[i] = v[dofs[i]]
        fx, my = friction_outputs(
            model.poly_n, u_s[:m], v_s[:m], node_first, iq1, iq1, xc, model.element_length,
            model.n_elements, offset, offset_rate, gap, gap_rate, stiffness, model.exponent,
            model.damping_factor, model.speed, model.spin, radius, model.cos_psi,
            model.sin_psi, model.head_height, model.mu, model.slip_scale, cand, n_cand)
        # [profile] record row
        row = out[rows]
        for c in range(width):
            row[c] = 0.0
        row[0] = t
        row[1] = total
        row[2] = fx
        row[3] = my
        row[4] = max_pen if k_lo <= k_hi else -screen
        row[5] = touching * model.spacing
        row[6] = xc
        row[7] = beta - 2.0 * math.pi * math.floor(beta / (2.0 * math.pi))
        e = shape_at(xc, model.element_length, 1.0 / model.element_length,
                     model.n_elements, sh, dsh, ddsh)
        w = 0.0
        for k in range(4):
            w += sh[k] * u[2 * e + k]
        row[8] = w
        row[9] = iterations
        col0 = 10
        for k in range(4):
            row[col0 + k] = u[model.first_vehicle + k]
            row[col0 + 4 + k] = v[model.first_vehicle + k]
            row[col0 + 8 + k] = a[model.first_vehicle + k]
        col0 += 12
        for j in range(ns):
            r = model.pad_rail[j]
            q = model.pad_sleeper[j]
            if model.pad_voided[j] == 1:
                closing = u[q] - u[r] - model.void_gap
                f = model.pad_k * closing + model.pad_c * (v[q] - v[r])
                if closing <= 0.0 or f < 0.0:
                    f = 0.0
            else:
                f = -(model.pad_k * (u[r] - u[q]) + model.pad_c * (v[r] - v[q]))
            row[col0 + j] = f
            row[col0 + ns + j] = u[q]
            row[col0 + 2 * ns + j] = v[q]
        rows += 1
    restore_fp_control(saved_fp)
    return done, rows


def record_width(model: Model) -> int:
    """Columns of one record row for this model."""
    return n_columns(model.n_sleepers)
