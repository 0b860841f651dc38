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

"""Newmark's constants, the matrix A of Eq. 71 and the tables of A^-1 the step reads.

With beta = 1/4, gamma = 1/2 the step equation (Eq. 71) is

    A u_{n+1} = b_n + F_nl(u_{n+1}),   A = K + gamma/(beta dt) C + 1/(beta dt^2) M,

where ``b_n`` collects the weights and the Newmark predictor terms.  Since A
is constant (factored once by substructures: solver.substructure), the
step is solved by condensation on the nonlinear set S (solver.windows):

    u = A^-1 b_n + A^-1 P_S F_nl(u_S).

The entries of A^-1[S, S] are tabulated once (a band about the rail's
diagonal, the voided pads' columns, the vehicle's block and, for several
wheels, a band about each distance between two axles: memory linear in the
track's length); ``set_inverse`` gathers A^-1[S, S] from them when S
changes.
"""

from typing import NamedTuple

import numba
import numpy as np

from .substructure import solve, solve_work, substructure, Substructure, track_partition
from .windows import window_rail_unknowns
from ..model.compiled import Csr, Model, to_scipy

BETA = 0.25
GAMMA = 0.5
#: A band offset that puts every lookup outside the band (a pair that does not couple)
FAR_PAIR = 1 << 40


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


def make_integrator(model: Model, dt: float, tolerance: float, max_iterations: int,
                    pairs=None) -> Integrator:
    """Factor A once and tabulate the entries of A^-1 that S can need.

    ``pairs`` = (pair of each two wheels, signed shift of each band) replaces
    ``axle_pairs``: a train's wheels change places (solver.train), so its
    bands are one per distance that can occur, and its pairs are set as the
    wheels change.
    """
    sub = substructure(newmark_matrix(model, dt), track_partition(model))
    n = model.n_dofs
    n_rail = 2 * model.n_nodes
    half = min(window_rail_unknowns(model), n_rail - 1)    # S's rail pairs lie within it
    band = np.zeros((n_rail, 2 * half + 1))
    pair_of, shifts = axle_pairs(model) if pairs is None else pairs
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
        widest = max(widest, abs(shifts[p]))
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
                k = gj - gi + offset        # outside the band: negligible (or a far pair)
                g[i, j] = rail[gi, k] if 0 <= k < rail.shape[1] else 0.0


@numba.njit(cache=True, nogil=True, inline='always')
def set_inverse(integ, first_vehicle, win, n_wheels, g):
    """Fill g[:M, :M] with A^-1[S, S] for the nonlinear set S in ``win``, block by block.

    Between wheel w and wheel v the entries come from the band about their
    axles' distance (``pair_of``; a pair of -1 is too far apart to couple
    through the rail: only its vehicle and voided-pad entries are kept); A^-1
    is symmetric, so the block below the diagonal is the one above it,
    mirrored.
    """
    start, dofs = win.start, win.dofs
    half = (integ.inv_band.shape[1] - 1) // 2
    for w in range(n_wheels):
        inverse_block(integ.inv_band, half, integ.inv_void, integ.void_index,
                      integ.inv_vehicle, first_vehicle, dofs, start[w], start[w + 1], start[w],
                      start[w + 1], g)
        for v in range(w + 1, n_wheels):
            pair = integ.pair_of[w, v]
            offset = integ.cross_shift[pair] + half if pair >= 0 else -FAR_PAIR
            inverse_block(integ.inv_cross[max(pair, 0)], offset,
                          integ.inv_void, integ.void_index, integ.inv_vehicle, first_vehicle,
                          dofs, start[w], start[w + 1], start[v], start[v + 1], g)
            for i in range(start[w], start[w + 1]):
                for j in range(start[v], start[v + 1]):
                    g[j, i] = g[i, j]
