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
nonlinear forces act only on a small set S of unknowns: per wheel, the rail
unknowns under its contact window and its contact mass m_bg1, and the pads
of voided sleepers.  Since A
is constant (factored once by substructures: solver.substructure), the
step is solved by condensation:

    u = A^-1 b_n + A^-1 P_S F_nl(u_S),

so Newton-Raphson iterates on the few unknowns u_S only, with the exact
Jacobian I - A^-1[S, S] dF_nl/du_S (this is Eq. 71 restricted to S).  The
entries of A^-1[S, S] are tabulated once (a band about the rail's diagonal,
the voided pads' columns, the vehicle's block and, for several wheels, a
band about each distance between two axles: memory linear in the track's
length), and the full update is a second solve whose right-hand side, the
converged forces, is zero behind the last wheel.  Every step ends with a
residual check; a step that does not converge stops the kernel with a
status the caller turns into an error.

With several wheels, S is made of one block per wheel (its window's rail
unknowns, its contact mass and the voided pads nearest to it), and every
block has its own Newton matrix I - G_ww J_w: the contact of one wheel
does not depend on another's unknowns, so J is block-diagonal, and the
blocks are coupled through G's off-diagonal blocks (the rail and the
vehicle between the wheels).  The residual is that of the whole set, with
every block of G, so a converged step solves the coupled Eq. 71; the
block-diagonal Newton matrix only makes the iteration converge linearly
at the rate of that coupling, which is small: A^-1 decays within a
fraction of a metre at these time steps (docs/MODEL.md).  One wheel is
one block: exactly the single-window step.

The pieces, as MuJoCo splits them: the compiled model (model.compiled) and
the :class:`Integrator` (the factor of A and its tables) are constant; the
:class:`State` is what a passage advances; the :class:`StepWork` holds the
scratch arrays, allocated once, with the :class:`Windows` (each wheel's
contact window, its geometry and its Newton block).  ``advance`` is a sequence of
named steps, each an inlined helper; ``section`` marks where each begins
(a no-op here: tools/profile_step.py compiles a copy that reads the cycle
counter there).
"""

import math
from typing import NamedTuple

import numba
import numpy as np

from .fpenv import flush_subnormals, restore_fp_control
from .record import (COL_CONTACT_FORCE, COL_CONTACT_LENGTH, COL_FLAT_ANGLE,
                     COL_FRICTION_FORCE, COL_FRICTION_TORQUE, COL_MAX_PENETRATION,
                     COL_NEWTON_ITERATIONS, COL_RAIL_DISPLACEMENT, COL_RAIL_IRREGULARITY, COL_T,
                     COL_VEHICLE_ACCELERATION, COL_VEHICLE_DISPLACEMENT, COL_VEHICLE_VELOCITY,
                     COL_WHEEL_POSITION, N_PER_SLEEPER, N_VEHICLE, SLEEPER_DISPLACEMENT,
                     SLEEPER_PAD_FORCE, SLEEPER_VELOCITY, STEP_COLUMNS, WHEEL_COLUMNS)
from .substructure import solve, solve_work, SolveWork, substructure, Substructure, \
    track_partition
from ..model.compiled import Csr, Model, to_scipy
from ..model.contact import (candidate_range, contact_law, friction_outputs, law_forces,
                             pad_force, pad_law, rail_reach, screened_points,
                             window_geometry, window_trend, WindowGeometry)
from ..model.rail import element_shear, rail_displacement_at
from ..model.rail_surface import unevenness_at

BETA = 0.25
GAMMA = 0.5

STATUS_OK = 0
STATUS_NEWTON_FAILED = 1
STATUS_NOT_FINITE = 2

#: reach margin (m) of the first try of a step's contact screening; a step
#: whose converged rail reach exceeds it is redone with a wider screen.
SCREEN_MARGIN = 3e-5
#: tries of a step's screening (each widens it) before the step fails
SCREEN_TRIES = 8

#: The step's sections, in the order ``advance`` enters them (the profile's rows).
SECTIONS = ('window (the set S)', 'right-hand side b_n', 'solve A^-1 b_n',
            'Newton: set-up and linear algebra', 'window geometry and screening',
            'contact forces (and Jacobian)', 'solve A^-1 P_S F', 'Newmark update',
            'friction (recorded steps)', 'record row')
(SEC_WINDOW, SEC_RHS, SEC_SOLVE, SEC_NEWTON, SEC_GEOMETRY, SEC_FORCES, SEC_CORRECTION,
 SEC_UPDATE, SEC_FRICTION, SEC_RECORD) = range(len(SECTIONS))
#: the profile's slot for time outside the sections
SEC_OUTSIDE = len(SECTIONS)


class Ell(NamedTuple):
    """A sparse matrix by its nonempty rows, each padded to one width (ELL format)."""

    rows: np.ndarray        # the nonempty rows
    cols: np.ndarray        # (rows, width) columns, 0 for padding
    data: np.ndarray        # (rows, width) values, 0 for padding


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
    inv_vehicle: np.ndarray  # (n_v, n_v): the vehicle's block of A^-1
    inv_cross: np.ndarray    # (pairs, rail unknowns, 2 h + 1): A^-1[g, g - D_p - h + k]
    cross_shift: np.ndarray  # (pairs,) D_p: rail unknowns between the axles of pair p
    pair_of: np.ndarray      # (W, W) the pair of two wheels, -1 on the diagonal
    damping: Ell             # C by rows, for the right-hand side


class State(NamedTuple):
    """Mutable state of one passage (arrays are updated in place)."""

    u: np.ndarray
    v: np.ndarray
    a: np.ndarray
    f_nl: np.ndarray         # nonlinear forces of the last step (warm start)
    clock: np.ndarray        # [t, x_start (axle 1), beta_start (axle 1), steps]
    status: np.ndarray       # [code, t, residual, iterations]
    beta_start: np.ndarray   # (W,) each wheel's flat angle at the start


class Windows(NamedTuple):
    """The wheels' contact windows and the nonlinear set S they make.

    S is one block per wheel, axle 1 first: the rail unknowns under its
    window, its contact mass (local index ``n_rail[w]``), then the unknowns
    of the voided pads nearest to it (the rail's, if outside the window, and
    the sleeper's).  The arrays of S are sized for the largest S
    (``set_capacity``), those of a block for the largest block; a step uses
    the first entries.  The geometry arrays have a row per wheel.
    """

    geometry: WindowGeometry  # of (W, NP) arrays, a row per wheel (``wheel_geometry``)
    start: np.ndarray        # (W + 1,) block w is S[start[w]:start[w + 1]]
    node_first: np.ndarray   # (W,) first rail node under window w
    n_rail: np.ndarray       # (W,) rail unknowns of block w
    n_void: np.ndarray       # (W,) voided pads in block w
    void_r: np.ndarray       # (W, voided pads) local index of each pad's rail unknown
    void_s: np.ndarray       # and of its sleeper
    dofs: np.ndarray         # S as global unknowns
    dofs_prev: np.ndarray    # S of the last step: where f_nl is nonzero
    g: np.ndarray            # (M, M) A^-1[S, S]
    jac: np.ndarray          # (W, m, m) dF_nl/du of each block
    newton: np.ndarray       # (W, m, m) I - A^-1[S_w, S_w] dF_nl/du_w
    u_s: np.ndarray          # the Newton iterate u_S
    v_s: np.ndarray          # its Newmark velocity
    lin_s: np.ndarray        # (A^-1 b_n)_S
    un_s: np.ndarray         # u_S of the last step
    vel_const: np.ndarray    # the part of v_S that u_S does not change
    force: np.ndarray        # F_nl(u_S)
    resid: np.ndarray        # minus the residual of Eq. 71 on S
    delta: np.ndarray        # the Newton correction
    screen: np.ndarray       # (W,) reach bound of each window's screening
    stale: np.ndarray        # (W,) int64: 1 where the geometry must be computed again
    n_cand: np.ndarray       # (W,) candidates of each window
    contact: np.ndarray      # (W, 3) contact force, largest penetration, points touching
    friction: np.ndarray     # (W, 2) friction force and torque (recorded steps)
    beta: np.ndarray         # (W,) each wheel's flat angle at this step
    round_rows: np.ndarray   # (W,) int64: 1 where a round wheel's rows hold every point


@numba.njit(cache=True, nogil=True, inline='always')
def wheel_geometry(rows, w):
    """Return the WindowGeometry of wheel w: views on its rows of ``rows`` (Windows.geometry)."""
    return WindowGeometry(rows.offset[w], rows.offset_rate[w], rows.gap[w], rows.gap_rate[w],
                          rows.radius[w], rows.stiffness[w], rows.candidates[w])


class StepWork(NamedTuple):
    """Scratch of ``advance``, allocated once per simulation (``make_work``)."""

    window: Windows
    u_lin: np.ndarray        # A^-1 b_n
    rhs: np.ndarray          # b_n
    pvec: np.ndarray         # a1 u + a2 v + a3 a: the mass's predictor terms
    qvec: np.ndarray         # a4 u + a5 v + a6 a: the damping's
    corr: np.ndarray         # A^-1 P_S F_nl
    f_rhs: np.ndarray        # the converged forces, zero off S between steps
    solve: SolveWork
    profile: np.ndarray      # (3, sections + 1) int64: see ``section``


def newmark_matrix(model: Model, dt: float):
    """Assemble A of Eq. 71 (scipy CSR) without the nonlinear tangent terms."""
    return (to_scipy(model.stiffness) + GAMMA / (BETA * dt) * to_scipy(model.damping)
            + 1.0 / (BETA * dt * dt) * to_scipy(model.mass)).tocsr()


def by_rows(matrix: Csr) -> Ell:
    """Return the nonempty rows of a CSR matrix, each padded to the longest.

    A fixed number of entries per row lets the right-hand side's loop run
    without the mispredicted branches of varying row lengths.
    """
    counts = np.diff(matrix.indptr)
    rows = np.flatnonzero(counts)
    width = max(int(counts.max()), 1)
    cols = np.zeros((rows.size, width), dtype=np.int64)
    data = np.zeros((rows.size, width))
    for r, g in enumerate(rows):
        lo, hi = matrix.indptr[g], matrix.indptr[g + 1]
        cols[r, :hi - lo] = matrix.indices[lo:hi]
        data[r, :hi - lo] = matrix.data[lo:hi]
    return Ell(rows.astype(np.int64), cols, data)


@numba.njit(cache=True, nogil=True)
def window_rail_unknowns(model):
    """Bound the number of rail unknowns under the window (window_unknowns)."""
    return 2 * (int(2.0 * model.window_half / model.element_length) + 4)


@numba.njit(cache=True, nogil=True)
def window_capacity(model):
    """Largest number of unknowns one block of the nonlinear set S can have."""
    return min(window_rail_unknowns(model) + 1 + 2 * model.void_rail.shape[0], model.n_dofs)


@numba.njit(cache=True, nogil=True)
def set_capacity(model):
    """Largest number of unknowns the nonlinear set S can have."""
    return min(model.n_wheels * (window_rail_unknowns(model) + 1)
               + 2 * model.void_rail.shape[0], model.n_dofs)


def axle_pairs(model: Model):
    """Return (pair of each two wheels, (W, W); rail unknowns between their axles, D_p).

    Pair p joins wheels w < w' (w ahead); D_p = 2 round(offset distance / element length).
    """
    n = model.n_wheels
    pair_of = np.full((n, n), -1, dtype=np.int64)
    shifts = []
    for w in range(n):
        for v in range(w + 1, n):
            pair_of[w, v] = pair_of[v, w] = len(shifts)
            distance = model.axle_offsets[v] - model.axle_offsets[w]
            shifts.append(2 * int(round(distance / model.element_length)))
    return pair_of, np.array(shifts, dtype=np.int64)


def make_integrator(model: Model, dt: float, tolerance: float,
                    max_iterations: int) -> Integrator:
    """Factor A once and tabulate the entries of A^-1 that S can need."""
    sub = substructure(newmark_matrix(model, dt), track_partition(model))
    n = model.n_dofs
    n_rail = 2 * model.n_nodes
    half = min(window_rail_unknowns(model), n_rail - 1)    # S's rail pairs lie within it
    band = np.zeros((n_rail, 2 * half + 1))
    pair_of, shifts = axle_pairs(model)
    cross = np.zeros((shifts.size, n_rail, 2 * half + 1))
    _inverse_band(sub, n, half, model.elements_per_bay, band, cross, shifts)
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
        void_index=void_index, inv_vehicle=sub.vehicle_inv, inv_cross=cross,
        cross_shift=shifts, pair_of=pair_of, damping=by_rows(model.damping))


def make_work(model: Model, integ: Integrator) -> StepWork:
    """Allocate the scratch arrays of ``advance`` once."""
    return StepWork(make_work_window(model), *[np.zeros(model.n_dofs) for _ in range(6)],
                    solve=solve_work(integ.sub),
                    profile=np.zeros((3, SEC_OUTSIDE + 1), dtype=np.int64))


def make_work_window(model: Model) -> Windows:
    """Allocate the Windows of ``model``'s wheels."""
    n_w = model.n_wheels
    cap = set_capacity(model)
    block = window_capacity(model)
    n_void = model.void_rail.shape[0]
    n_pts = model.psi.shape[0]

    def vectors(count, size, dtype=float):
        return [np.zeros(size, dtype=dtype) for _ in range(count)]

    window = Windows(WindowGeometry(*[np.zeros((n_w, n_pts)) for _ in range(6)],
                                    np.zeros((n_w, n_pts), dtype=np.int64)),
                     np.zeros(n_w + 1, dtype=np.int64), *vectors(3, n_w, np.int64),
                     *[np.zeros((n_w, n_void), dtype=np.int64) for _ in range(2)],
                     *vectors(2, cap, np.int64), np.zeros((cap, cap)),
                     *[np.zeros((n_w, block, block)) for _ in range(2)], *vectors(8, cap),
                     np.zeros(n_w), np.ones(n_w, dtype=np.int64), np.zeros(n_w, dtype=np.int64),
                     np.zeros((n_w, 3)), np.zeros((n_w, 2)), np.zeros(n_w),
                     np.zeros(n_w, dtype=np.int64))
    return window


@numba.njit(cache=True, nogil=True)
def _inverse_band(sub, n, half, epb, band, cross, shifts):
    """Fill ``band[g, k] = A^-1[g, g - half + k]`` for the rail unknowns g, and ``cross``.

    ``cross[p, g, k] = A^-1[g, g - shifts[p] - half + k]``: the band about
    the distance between the axles of pair p.  Column g is the response to
    a unit load at g; only the unknowns the bands need are kept, so each
    solve writes just the sleepers around g: the whole band costs time
    linear in the track's length.
    """
    n_rail = band.shape[0]
    work = solve_work(sub)
    unit = np.zeros(n)
    out = np.zeros(n)
    widest = 0
    for p in range(shifts.shape[0]):
        widest = max(widest, shifts[p])
    reach = (half + widest) // (2 * epb) + 2    # sleepers on either side that cover the bands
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
            for p in range(shifts.shape[0]):
                h = g - shifts[p] - half + k
                if 0 <= h < n_rail:
                    cross[p, g, k] = out[h]


@numba.njit(cache=True, nogil=True, inline='always')
def inverse_block(rail, offset, inv_void, void_index, inv_vehicle, first_vehicle, dofs, a_lo,
                  a_hi, b_lo, b_hi, g):
    """Fill g[a_lo:a_hi, b_lo:b_hi] with the entries of A^-1 between two blocks of S.

    ``rail`` holds A^-1 between rail unknowns gi and gj at
    ``rail[gi, gj - gi + offset]``: the band about the diagonal within one
    block, the band about the axles' distance between two wheels' blocks.
    The other tables are an Integrator's: a voided pad's column of A^-1, the
    vehicle's block; track and vehicle are not coupled in A, so their mixed
    entries are zero.  (The tables are passed as arrays: a helper called per
    entry with the Integrator costs a reference count per array in it.)
    """
    for i in range(a_lo, a_hi):
        gi = dofs[i]
        ki = void_index[gi]
        for j in range(b_lo, b_hi):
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
                g[i, j] = rail[gi, gj - gi + offset]


@numba.njit(cache=True, nogil=True, inline='always')
def set_inverse(integ, first_vehicle, win, n_wheels, g):
    """Fill g[:M, :M] with A^-1[S, S] for the nonlinear set S in ``win``, block by block.

    Between wheel w and wheel v behind it the entries come from the band
    about their axles' distance; A^-1 is symmetric, so the block below the
    diagonal is the one above it, mirrored.
    """
    start, dofs = win.start, win.dofs
    half = (integ.inv_band.shape[1] - 1) // 2
    for w in range(n_wheels):
        inverse_block(integ.inv_band, half, integ.inv_void, integ.void_index,
                      integ.inv_vehicle, first_vehicle, dofs, start[w], start[w + 1], start[w],
                      start[w + 1], g)
        for v in range(w + 1, n_wheels):
            pair = integ.pair_of[w, v]
            inverse_block(integ.inv_cross[pair], integ.cross_shift[pair] + half,
                          integ.inv_void, integ.void_index, integ.inv_vehicle, first_vehicle,
                          dofs, start[w], start[w + 1], start[v], start[v + 1], g)
            for i in range(start[w], start[w + 1]):
                for j in range(start[v], start[v + 1]):
                    g[j, i] = g[i, j]


def new_state(model: Model, u, x_start: float, beta_start) -> State:
    """Make a state at rest in displacement ``u`` (zero accelerations: equilibrium).

    ``x_start`` is axle 1's position, ``beta_start`` each wheel's flat angle
    (one number: every wheel's).
    """
    n = model.n_dofs
    betas = np.broadcast_to(np.asarray(beta_start, dtype=float), (model.n_wheels,)).copy()
    return State(u=np.array(u, dtype=float), v=np.zeros(n), a=np.zeros(n),
                 f_nl=np.zeros(n), clock=np.array([0.0, x_start, betas[0], 0.0]),
                 status=np.zeros(4), beta_start=betas)


@numba.njit(cache=True, nogil=True, fastmath={'contract'}, inline='always')
def newmark_rhs(rail_element_mass, n_nodes, point_mass, damping, load, p, q, out):
    """Form the right-hand side b_n = load + M p + C q of Eq. 71 in ``out``.

    M is the rail's consistent mass (every element has the same 4x4 M_e of
    Eq. 8, so a rail node's two rows are one stencil over its neighbours)
    plus the lumped masses; C is sparse (pads, ballast, vehicle and any
    Rayleigh damping of the rail), given by rows (``Ell``).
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
    c_rows, c_cols, c_data = damping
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
def nearest_wheel(model, x_lead, g):
    """Return the wheel nearest to the rail unknown g (its node's x), axle 1 at ``x_lead``."""
    x = (g // 2) * model.element_length
    best = 0
    for w in range(1, model.n_wheels):
        if abs(x - x_lead + model.axle_offsets[w]) < abs(x - x_lead + model.axle_offsets[best]):
            best = w
    return best


@numba.njit(cache=True, nogil=True, inline='always')
def window_unknowns(model, x_lead, dofs, start, node_firsts, n_rails, n_voids, void_r,
                    void_s):
    """Fill ``dofs`` with the nonlinear set S, axle 1 at ``x_lead``, and its blocks' arrays.

    Block w: the rail unknowns under wheel w's window, its contact mass, then
    each voided pad nearest to it (its rail unknown if outside the window,
    its sleeper); ``void_r``, ``void_s`` get their local indices.  The
    arrays are a Windows' (``win_unknowns``).  Returns M, the size of S.
    """
    le = model.element_length
    pos = 0
    for w in range(model.n_wheels):
        x_centre = x_lead - model.axle_offsets[w]
        e_lo = min(max(int((x_centre - model.window_half) / le), 0), model.n_elements - 1)
        e_hi = min(max(int((x_centre + model.window_half) / le), 0), model.n_elements - 1)
        node_first = e_lo
        n_rail = 2 * (e_hi + 2 - e_lo)
        start[w] = pos
        node_firsts[w] = node_first
        n_rails[w] = n_rail
        for i in range(n_rail):
            dofs[pos + i] = 2 * node_first + i
        dofs[pos + n_rail] = model.contact_dofs[w]
        m = n_rail + 1
        count = 0
        for p in range(model.void_rail.shape[0]):
            g = model.void_rail[p]
            if model.n_wheels > 1 and nearest_wheel(model, x_lead, g) != w:
                continue
            if 2 * node_first <= g < 2 * node_first + n_rail:
                void_r[w, count] = g - 2 * node_first
            else:
                dofs[pos + m] = g
                void_r[w, count] = m
                m += 1
            dofs[pos + m] = model.void_sleeper[p]
            void_s[w, count] = m
            m += 1
            count += 1
        n_voids[w] = count
        pos += m
    start[model.n_wheels] = pos
    return pos


@numba.njit(cache=True, nogil=True, inline='always')
def win_unknowns(model, x_lead, win):
    """``window_unknowns`` into ``win``'s arrays (passed one by one: see docs/PERFORMANCE.md)."""
    return window_unknowns(model, x_lead, win.dofs, win.start, win.node_first, win.n_rail,
                           win.n_void, win.void_r, win.void_s)


class NonlinearSet(NamedTuple):
    """The nonlinear set S at one position, for the slow paths (statics, reference)."""

    dofs: np.ndarray         # S as global unknowns
    start: np.ndarray        # (W + 1,) block w is dofs[start[w]:start[w + 1]]
    node_first: np.ndarray   # (W,) first rail node under each window
    n_rail: np.ndarray       # (W,) rail unknowns of each block (local index of m_bg1)
    void_r: list             # per block: local rail index of each of its voided pads
    void_s: list             # and of its sleeper

    def block(self, w):
        """Return the global unknowns of block w."""
        return self.dofs[self.start[w]:self.start[w + 1]]


def nonlinear_set(model: Model, x_lead: float) -> NonlinearSet:
    """Return S with axle 1 at ``x_lead``: the Python face of ``window_unknowns``."""
    work = make_work_window(model)
    m = win_unknowns(model, x_lead, work)
    n_void = work.n_void
    return NonlinearSet(work.dofs[:m].copy(), work.start.copy(), work.node_first.copy(),
                        work.n_rail.copy(),
                        [work.void_r[w, :n_void[w]].copy() for w in range(model.n_wheels)],
                        [work.void_s[w, :n_void[w]].copy() for w in range(model.n_wheels)])


def window_set(model: Model, x_centre: float):
    """Return (S as global unknowns, first rail node, local m_bg1, voided rail, voided sleeper).

    For one wheel; the slow paths' and the checks' face of ``window_unknowns``.
    """
    if model.n_wheels != 1:
        raise ValueError('window_set is for one wheel; use nonlinear_set')
    s = nonlinear_set(model, x_centre)
    return s.dofs, int(s.node_first[0]), int(s.n_rail[0]), s.void_r[0], s.void_s[0]


@numba.njit(cache=True, nogil=True, inline='always')
def section(profile, k):
    """Mark the start of the step's section k (``SECTIONS``); a no-op here.

    tools/profile_step.py compiles the kernel with a version of this that
    charges the cycles since the last mark to the section then running.
    """


@numba.njit(cache=True, nogil=True, fastmath={'contract'}, inline='always')
def condense_window(dofs, g, lin_s, un_s, vel_const, u_s, m, a5, a6, u_lin, u, v, a, f_nl):
    """Restrict Eq. 71 to S: (A^-1 b_n)_S, the velocity terms, a warm start.

    ``g`` holds A^-1[S, S] (``set_inverse``); the other arrays are a
    Windows' (passed one by one: see ``block_forces``).  The first iterate
    is u_S = (A^-1 b_n)_S + A^-1[S, S] F_nl of the last step, the product
    over the unknowns a force acts on (each entry sums them in the same
    order as over all, so the result is the same).
    """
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


@numba.njit(cache=True, nogil=True, inline='always')
def same_unknowns(dofs, dofs_prev, m, m_prev):
    """Tell whether the set S (its first ``m`` unknowns) is the last step's."""
    if m != m_prev:
        return False
    for i in range(m):
        if dofs[i] != dofs_prev[i]:
            return False
    return True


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


@numba.njit(cache=True, nogil=True, inline='always')
def block_size(start, w):
    """First unknown and size of block w of S (``start``: a Windows' block starts)."""
    return start[w], start[w + 1] - start[w]


@numba.njit(cache=True, nogil=True, fastmath={'contract'}, inline='always')
def block_forces(law, rows, blocks, n_cand, u_s, v_s, force, jac, contact, w, x_centre,
                 rates, with_jacobian):
    """F_nl and (if asked) its Jacobian on block w, from its wheel's contact and voided pads.

    ``law`` is the model's ContactLaw, ``x_centre`` where wheel w is; the
    arrays are a Windows' (``rows`` its geometry, ``blocks`` = (start,
    node_first, n_rail, n_void, void_r, void_s)), passed one by one because
    an inlined helper given the whole Windows counts a reference per array
    in it (docs/PERFORMANCE.md).  Keeps the wheel's contact force, largest
    penetration and points in contact in ``contact[w]``.
    """
    start, node_first, n_rail, n_void, void_r, void_s = blocks
    s0, m = block_size(start, w)
    nr = n_rail[w]
    nv = n_void[w]
    total, max_pen, touching = law_forces(
        law, wheel_geometry(rows, w), n_cand[w], u_s[s0:s0 + m], v_s[s0:s0 + m],
        node_first[w], nr, nr, x_centre, void_r[w, :nv], void_s[w, :nv], rates,
        force[s0:s0 + m], jac[w, :m, :m], with_jacobian)
    contact[w, 0] = total
    contact[w, 1] = max_pen
    contact[w, 2] = touching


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
def widen_screens(u_s, start, n_rail, screen, stale, element_length):
    """Widen the screen of every window the converged rail reaches beyond; tell if any.

    The arrays are a Windows' (passed one by one: see ``block_forces``).
    """
    wider = False
    for w in range(screen.shape[0]):
        s0 = start[w]
        nr = n_rail[w]
        reach = rail_reach(u_s[s0:s0 + nr + 1], nr, nr, element_length)
        if reach > screen[w]:          # a point outside the screen might touch
            screen[w] = reach + 2.0 * SCREEN_MARGIN
            stale[w] = 1
            wider = True
    return wider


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
    for w in range(n_w):
        s0 = win.start[w]
        nr = win.n_rail[w]
        win.screen[w] = rail_reach(u_s[s0:s0 + nr + 1], nr, nr, model.element_length) \
            + SCREEN_MARGIN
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
                             x_lead - model.axle_offsets[w], rates, with_jacobian)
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
                             model.element_length):
            break
        converged = False
    for w in range(n_w):
        if win.n_cand[w] == 0:
            win.contact[w, 1] = -win.screen[w]
    return converged, iterations, res_norm


@numba.njit(cache=True, nogil=True, inline='always')
def scatter_forces(layout, dofs, dofs_prev, force, m, m_prev, f_nl, f_rhs):
    """Move the converged F_nl from S into the global vectors; say where they act.

    Clears the last step's forces, writes this step's into ``f_nl`` (the
    next warm start) and ``f_rhs`` (the correction's right-hand side), and
    returns (any force, first and last bay, first and last sleeper under a
    force): the correction solve's forward work is needed only there.
    ``layout`` is the Model's (elements_per_bay, n_sleepers, n_nodes,
    first_vehicle, first_sleeper); the arrays are a Windows'.
    """
    epb, n_sleepers, n_nodes, first_vehicle, first_sleeper = layout
    for i in range(m_prev):
        f_nl[dofs_prev[i]] = 0.0
    bay_lo = n_sleepers - 1
    bay_hi = -1
    sleeper_lo = n_sleepers
    sleeper_hi = -1
    any_force = False
    for j in range(m):
        g_j = dofs[j]
        f_nl[g_j] = force[j]
        dofs_prev[j] = g_j
        if force[j] != 0.0:
            any_force = True
            f_rhs[g_j] = force[j]
            if g_j < 2 * n_nodes:                   # rail
                node = g_j // 2
                if node % epb == 0:                 # above a sleeper
                    sleeper_lo = min(sleeper_lo, node // epb)
                    sleeper_hi = max(sleeper_hi, node // epb)
                else:
                    bay_lo = min(bay_lo, node // epb)
                    bay_hi = max(bay_hi, node // epb)
            elif g_j < first_vehicle:               # a voided pad's sleeper
                sleeper = (g_j - first_sleeper) // 4
                sleeper_lo = min(sleeper_lo, sleeper)
                sleeper_hi = max(sleeper_hi, sleeper)
    return any_force, bay_lo, bay_hi, sleeper_lo, sleeper_hi


@numba.njit(cache=True, nogil=True, fastmath={'contract'}, inline='always')
def newmark_update(coef, u_lin, corr, u, v, a, pvec, qvec):
    """Update u = u_lin + A^-1 P_S F, then the Newmark accelerations and velocities.

    ``coef`` is the Integrator's (dt, a1, ..., a6).  Also forms the next
    step's predictor terms.  Returns the number of non-finite values (x - x
    is 0 unless x is NaN or inf; an integer sum vectorises, a float sum must
    keep its order).
    """
    dt, a1, a2, a3, a4, a5, a6 = coef
    not_finite = 0
    for i in range(u.shape[0]):
        u_new = u_lin[i] + corr[i]
        a_new = a1 * (u_new - u[i]) - a2 * v[i] - a3 * a[i]
        v_new = v[i] + dt * ((1.0 - GAMMA) * a[i] + GAMMA * a_new)
        a[i] = a_new
        u[i] = u_new
        v[i] = v_new
        pvec[i] = a1 * u_new + a2 * v_new + a3 * a_new
        qvec[i] = a4 * u_new + a5 * v_new + a6 * a_new
        not_finite += (a_new - a_new) != 0.0
    return not_finite


@numba.njit(cache=True, nogil=True, fastmath={'contract'}, inline='always')
def chain_point(chain, first_vehicle, w, k, x):
    """Value of m_bg(k+1) of wheel w's chain (the Model's ``chain``) in the global vector ``x``."""
    s = 0.0
    for j in range(chain.shape[2]):
        s += chain[w, k, j] * x[first_vehicle + j]
    return s


@numba.njit(cache=True, nogil=True, fastmath={'contract'}, inline='always')
def write_rail_sensors(row, model, first, u, a):
    """Write the site's rail sensors into ``row`` from column ``first`` on.

    Each shear bridge reads EI w''' at its crib (the mean of the elements
    either side when it stands on a node), each rail-foot accelerometer the
    rail's w_tt at its x from the Hermite interpolation of the accelerations.
    """
    n_b = model.bridge_elements.shape[0]
    for b in range(n_b):
        row[first + b] = 0.5 * (
            element_shear(model.poly_n, u, model.bridge_elements[b, 0],
                          model.bending_stiffness, model.element_length)
            + element_shear(model.poly_n, u, model.bridge_elements[b, 1],
                            model.bending_stiffness, model.element_length))
    for i in range(model.accelerometer_x.shape[0]):
        row[first + n_b + i] = rail_displacement_at(model.poly_n, a, model.accelerometer_x[i],
                                                    model.element_length, model.n_elements)


@numba.njit(cache=True, nogil=True, fastmath={'contract'}, inline='always')
def write_record(row, model, win, t, x_lead, iterations, u, v, a):
    """Write one record row (solver.record's layout): the virtual sensors of a step.

    Per wheel: ``win.contact`` (contact force, largest penetration, points in
    contact), ``win.friction`` (force, torque), its flat angle ``win.beta``;
    then the sleepers and the rail sensors (:func:`write_rail_sensors`).
    """
    ns = model.n_sleepers
    n_w = model.n_wheels
    chain, fv = model.chain, model.first_vehicle
    pads = pad_law(model)
    row[COL_T] = t
    row[COL_NEWTON_ITERATIONS] = iterations
    for w in range(n_w):
        out = row[STEP_COLUMNS + w * WHEEL_COLUMNS:STEP_COLUMNS + (w + 1) * WHEEL_COLUMNS]
        xc = x_lead - model.axle_offsets[w]
        beta = win.beta[w]
        out[COL_CONTACT_FORCE] = win.contact[w, 0]
        out[COL_FRICTION_FORCE] = win.friction[w, 0]
        out[COL_FRICTION_TORQUE] = win.friction[w, 1]
        out[COL_MAX_PENETRATION] = win.contact[w, 1]
        out[COL_CONTACT_LENGTH] = win.contact[w, 2] * model.spacing * model.point_stride[w]
        out[COL_WHEEL_POSITION] = xc
        out[COL_FLAT_ANGLE] = beta - 2.0 * math.pi * math.floor(beta / (2.0 * math.pi))
        out[COL_RAIL_DISPLACEMENT] = rail_displacement_at(model.poly_n, u, xc,
                                                          model.element_length,
                                                          model.n_elements)
        out[COL_RAIL_IRREGULARITY] = unevenness_at(model.surface, xc)[0] \
            if model.surface.on else 0.0
        for k in range(N_VEHICLE):
            out[COL_VEHICLE_DISPLACEMENT + k] = chain_point(chain, fv, w, k, u)
            out[COL_VEHICLE_VELOCITY + k] = chain_point(chain, fv, w, k, v)
            out[COL_VEHICLE_ACCELERATION + k] = chain_point(chain, fv, w, k, a)
    first = STEP_COLUMNS + n_w * WHEEL_COLUMNS
    pad_cols = first + SLEEPER_PAD_FORCE * ns
    sleepers_u = first + SLEEPER_DISPLACEMENT * ns
    sleepers_v = first + SLEEPER_VELOCITY * ns
    for j in range(ns):
        row[pad_cols + j] = pad_force(pads, j, u, v)
        row[sleepers_u + j] = u[pads.sleeper[j]]
        row[sleepers_v + j] = v[pads.sleeper[j]]
    write_rail_sensors(row, model, first + N_PER_SLEEPER * ns, u, a)


@numba.njit(cache=True, nogil=True, fastmath={'contract'}, inline='always')
def record_friction(model, win, x_lead, u, v, wanted):
    """Each wheel's friction force and torque (Eqs. 61-66) at the converged state.

    NaN when not ``wanted``: a step recorded for its other channels only.
    """
    for w in range(model.n_wheels):
        if not wanted:
            win.friction[w, 0] = math.nan
            win.friction[w, 1] = math.nan
            continue
        s0, m = block_size(win.start, w)
        for i in range(s0, s0 + m):
            win.u_s[i] = u[win.dofs[i]]
            win.v_s[i] = v[win.dofs[i]]
        nr = win.n_rail[w]
        fx, my = friction_outputs(model, wheel_geometry(win.geometry, w), win.n_cand[w],
                                  win.u_s[s0:s0 + m], win.v_s[s0:s0 + m], win.node_first[w],
                                  nr, nr, x_lead - model.axle_offsets[w])
        win.friction[w, 0] = fx
        win.friction[w, 1] = my


@numba.njit(cache=True, nogil=True, inline='always')
def _fail(state, code, t, residual, iterations):
    """Stop with a status the caller turns into an error (simulation.Passage)."""
    state.status[0] = code
    state.status[1] = t
    state.status[2] = residual
    state.status[3] = iterations


@numba.njit(cache=True, nogil=True, fastmath={'contract'}, inline='always')
def begin_advance(model, integ, state, work):
    """Set up a call of ``advance``; return what its steps' helpers take, and M of S.

    The helpers take the ContactLaw, the Newmark coefficients (dt, a1, ...,
    a6), (a4, tolerance, most iterations) and the Model's layout scalars
    instead of the Model and Integrator (see ``block_forces``).  Also: the
    set S at the state's position (the last step's, for ``scatter_forces``),
    the Newmark predictor terms (the update keeps them), and the round
    wheels' geometry rows marked to be filled again.
    """
    u, v, a, win = state.u, state.v, state.a, work.window
    coef = (integ.dt, integ.a1, integ.a2, integ.a3, integ.a4, integ.a5, integ.a6)
    newton_setup = (integ.a4, integ.tolerance, integ.max_iterations)
    layout = (model.elements_per_bay, model.n_sleepers, model.n_nodes, model.first_vehicle,
              model.first_sleeper)
    m_prev = window_unknowns(model, state.clock[1] + model.speed * state.clock[0], win.dofs,
                             win.start, win.node_first, win.n_rail, win.n_void, win.void_r,
                             win.void_s)
    for i in range(m_prev):
        win.dofs_prev[i] = win.dofs[i]
    for i in range(model.n_dofs):
        work.pvec[i] = integ.a1 * u[i] + integ.a2 * v[i] + integ.a3 * a[i]
        work.qvec[i] = integ.a4 * u[i] + integ.a5 * v[i] + integ.a6 * a[i]
    for w in range(model.n_wheels):
        win.round_rows[w] = 0
    return contact_law(model), coef, newton_setup, layout, m_prev


# The step kernel's compile options.  ``_nrt=False`` compiles it without
# numba's runtime: with it, every array handed to an inlined helper (each one
# of a tuple argument) cost an atomic increment and decrement of its
# reference count, 11 to 16 % of the step (docs/PERFORMANCE.md, "Reference
# counts").  The kernel allocates nothing, so it needs no runtime; without
# one, an allocation is a typing error at compile time, not a leak.
# Helpers it calls without inlining keep the runtime, and their reference
# counts on its arrays (which carry no runtime record) are no-ops.
# test_code_health checks that the option still removes the counts.
STEP_KERNEL_OPTIONS = dict(cache=True, nogil=True, fastmath={'contract'}, _nrt=False)


@numba.njit(**STEP_KERNEL_OPTIONS)
def advance(model, integ, state, work, n_steps, x_end, record_every, record_phase,
            friction_every, out):
    """Advance ``state`` by up to ``n_steps`` Newmark steps.

    Writes one record row for every step whose count since the start of the
    passage plus ``record_phase`` is a multiple of ``record_every`` (1: every
    step; the phase lets a caller keep a grid across passages); the outputs
    that only the record needs (pad forces, rail sensors) are computed on those
    steps only, the friction only where that count is a multiple of
    ``friction_every`` too (NaN elsewhere).  Stops early when axle 1 reaches
    ``x_end`` or a step fails (``state.status[0]`` then says why).  Returns
    (steps done, rows written).  ``work`` is the scratch (``make_work``).  Subnormal numbers
    are flushed to zero while it runs (solver.fpenv).

    It is compiled without numba's runtime (``STEP_KERNEL_OPTIONS``), so
    without reference counts: the kernel allocates nothing (an allocation
    would not compile), returns no array, and every array it touches is
    held by its caller for the whole call.
    """
    saved_fp = flush_subnormals()
    profile = work.profile
    section(profile, SEC_OUTSIDE)
    win = work.window
    law, coef, newton_setup, layout, m_prev = begin_advance(model, integ, state, work)
    u, v, a, f_nl = state.u, state.v, state.a, state.f_nl
    ns = model.n_sleepers
    n_bays = integ.sub.n_bays
    done = 0
    rows = 0
    have_set = False                # g holds A^-1[S, S] of the last step's S
    for step in range(n_steps):
        t = state.clock[0] + integ.dt
        x_lead = state.clock[1] + model.speed * t
        if x_lead > x_end + 1e-12:
            break
        for w in range(model.n_wheels):
            win.beta[w] = state.beta_start[w] - model.spin * t
        section(profile, SEC_WINDOW)
        m = window_unknowns(model, x_lead, win.dofs, win.start, win.node_first, win.n_rail,
                            win.n_void, win.void_r, win.void_s)
        section(profile, SEC_RHS)
        newmark_rhs(model.rail_element_mass, model.n_nodes, model.point_mass, integ.damping,
                    model.load, work.pvec, work.qvec, work.rhs)
        section(profile, SEC_SOLVE)
        solve(integ.sub, work.rhs, work.u_lin, work.solve, 0, n_bays - 1, 0, ns - 1, 0,
              ns - 1)
        section(profile, SEC_NEWTON)
        # A^-1[S, S] is gathered again only when S changed: the window moves on
        # by a rail element every few tens of steps.
        if not (have_set and same_unknowns(win.dofs, win.dofs_prev, m, m_prev)):
            set_inverse(integ, model.first_vehicle, win, model.n_wheels, win.g)
            have_set = True
        condense_window(win.dofs, win.g, win.lin_s, win.un_s, win.vel_const, win.u_s, m,
                        integ.a5, integ.a6, work.u_lin, u, v, a, f_nl)
        converged, iterations, res_norm = solve_window(model, law, newton_setup, win, m,
                                                       x_lead, profile)
        if not converged:
            _fail(state, STATUS_NEWTON_FAILED if res_norm == res_norm else STATUS_NOT_FINITE,
                  t, res_norm, iterations)
            break
        section(profile, SEC_CORRECTION)
        any_force, bay_lo, bay_hi, sl_lo, sl_hi = scatter_forces(
            layout, win.dofs, win.dofs_prev, win.force, m, m_prev, f_nl, work.f_rhs)
        m_prev = m
        if any_force:
            solve(integ.sub, work.f_rhs, work.corr, work.solve, bay_lo, bay_hi, sl_lo, sl_hi,
                  0, ns - 1)
            for j in range(m):
                work.f_rhs[win.dofs[j]] = 0.0
        else:
            work.corr[:] = 0.0
        section(profile, SEC_UPDATE)
        if newmark_update(coef, work.u_lin, work.corr, u, v, a, work.pvec, work.qvec):
            _fail(state, STATUS_NOT_FINITE, t, 0.0, 0)   # the clock stays at the last good step
            break
        state.clock[0] = t
        state.clock[3] += 1.0
        done += 1
        count = int(state.clock[3]) + record_phase
        if count % record_every != 0:
            continue
        section(profile, SEC_FRICTION)
        record_friction(model, win, x_lead, u, v, count % friction_every == 0)
        section(profile, SEC_RECORD)
        write_record(out[rows], model, win, t, x_lead, iterations, u, v, a)
        rows += 1
    section(profile, SEC_OUTSIDE)
    restore_fp_control(saved_fp)
    return done, rows
