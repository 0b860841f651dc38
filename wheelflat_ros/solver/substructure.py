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

"""Substructured solve of the constant Newmark matrix A.

The unknowns split into the *interiors* I of the bays (the rail nodes
between two sleepers), the *separators* S (each sleeper's rail node, the
sleeper and its three ballast masses) and the vehicle, which A does not
couple to the track (the contact is nonlinear).  A bay's interior is
coupled only to the rail nodes at its two ends, so

    A = [A_II  A_IS]      A_II block-diagonal by bays,
        [A_SI  A_SS],

and with W = A_II,b^-1 A_IS,b (n_int x 4), the same for every bay of the
uniform track,

    y_I,b = A_II,b^-1 b_I,b                          (banded LDL^T)
    (A_SS - sum_b A_SI,b W) x_S = b_S - sum_b A_SI,b y_I,b     (Schur)
    x_I,b = y_I,b - W x_S,b.

A_II,b is a beam's band (half-width 3), factored as L D L^T without fill.
The bays are worked on together, bay index innermost, so each operation of
the band solve and each product of W or A_SI is one vector operation
across the bays.  The Schur complement is block-tridiagonal over sleepers
in blocks of six, solved from both ends (solver.blocktri).

A right-hand side that lives under the wheel (the contact forces) is solved
with forward work only there; beyond it the solution is propagated: see
``solve``.
"""

from typing import NamedTuple

import numba
import numpy as np
import scipy.sparse as sp

from .blocktri import twisted_factor, twisted_solve, TwistedFactor, WIDTH


class Partition(NamedTuple):
    """The unknowns of the track split for the substructured solve."""

    bay_first: np.ndarray         # (n_bays,) first unknown of each bay's interior
    n_interior: int               # unknowns in one bay's interior
    bay_ends: np.ndarray          # (n_bays, 4) w, theta of the rail nodes at its ends
    separator_blocks: np.ndarray  # (n_sleepers, 6) rail w, theta, sleeper, ballast 1-3
    vehicle: np.ndarray           # the vehicle's unknowns


def track_partition(model) -> Partition:
    """Split a compiled model's unknowns into bay interiors, separators and the vehicle.

    A bay's interior is its rail nodes strictly between two sleepers: they
    are consecutive unknowns, coupled only to the rail nodes above the
    sleepers at the bay's ends.  The separators are, per sleeper, the rail
    node above it, the sleeper and its ballast column (six unknowns, in the
    numbering of model.track).  Once the interiors are condensed, each
    sleeper's block is coupled only to its neighbours' (through the
    condensed rail and the ballast shear elements).  The vehicle is coupled
    to the track only through the contact.
    """
    rail = 2 * model.elements_per_bay * np.arange(model.n_sleepers, dtype=np.int64)
    sleeper = model.first_sleeper + 4 * np.arange(model.n_sleepers, dtype=np.int64)
    blocks = np.stack([rail, rail + 1, sleeper, sleeper + 1, sleeper + 2, sleeper + 3], axis=1)
    ends = np.hstack([blocks[:-1, :2], blocks[1:, :2]])
    return Partition(bay_first=rail[:-1] + 2, n_interior=2 * (model.elements_per_bay - 1),
                     bay_ends=ends, separator_blocks=blocks,
                     vehicle=np.arange(model.first_vehicle, model.n_dofs, dtype=np.int64))


class Substructure(NamedTuple):
    """The factor of A by bays: interiors condensed on the separators."""

    bay_first: int          # first global unknown of bay 0's interior
    bay_stride: int         # bay b's interior starts at bay_first + b bay_stride
    n_bays: int
    band_lower: np.ndarray  # (n_int, 3): L[k, k-1-j] of A_II,b = L D L^T, every bay's
    band_upper: np.ndarray  # (n_int, 3): L[k+1+j, k] (zero outside the matrix)
    band_dinv: np.ndarray   # (n_int,): 1 / D
    si_end: np.ndarray      # (nnz,) the nonzeros of A_SI,b: which end unknown (0..3),
    si_int: np.ndarray      # (nnz,) which interior unknown,
    si_val: np.ndarray      # (nnz,) and the value
    w: np.ndarray           # (n_int, 4): A_II,b^-1 A_IS,b
    sep_dofs: np.ndarray    # (n_sleepers, 6) global unknowns of each sleeper's block
    schur: TwistedFactor    # factor of the Schur complement, by sleeper
    vehicle: np.ndarray     # (n_v,) the vehicle's unknowns
    vehicle_inv: np.ndarray  # (n_v, n_v) the inverse of its block of A


def substructure(matrix: sp.spmatrix, part: Partition) -> Substructure:
    """Factor ``matrix`` over the bay interiors, separator blocks and vehicle of ``part``.

    ``bay_first[b]`` is the first of the ``n_interior`` consecutive unknowns
    of bay b's interior (equally spaced), ``bay_ends[b]`` the four unknowns
    (w, theta at the left end, then at the right end) it couples to;
    ``separator_blocks`` are the sleepers' six unknowns each, in order along
    the track and starting with the rail node's w and theta (bay b lies
    between sleepers b and b + 1), each block coupled only to its
    neighbours once the interiors are condensed; ``vehicle`` the unknowns
    coupled to nothing else.  Raises ValueError when the matrix does not
    have that structure or its bays differ.
    """
    bay_first, n_interior, bay_ends, separator_blocks, vehicle = part
    a = sp.csr_matrix(matrix)
    n = a.shape[0]
    bay_first = np.asarray(bay_first, dtype=np.int64)
    n_bays = bay_first.size
    bay_ends = np.asarray(bay_ends, dtype=np.int64).reshape(n_bays, 4)
    vehicle = np.asarray(vehicle, dtype=np.int64)
    sep_dofs = np.array(separator_blocks, dtype=np.int64).reshape(-1, WIDTH)
    if sep_dofs.shape[0] != n_bays + 1 or (n_bays and not np.array_equal(
            bay_ends, np.hstack([sep_dofs[:-1, :2], sep_dofs[1:, :2]]))):
        raise ValueError('bay b must lie between the rail nodes of sleepers b and b + 1')
    stride = int(bay_first[1] - bay_first[0]) if n_bays > 1 else 0
    if np.any(bay_first != bay_first[0] + stride * np.arange(n_bays)):
        raise ValueError('the bays must be equally spaced in the unknowns')
    sep_global = sep_dofs.reshape(-1)
    sep_local = np.full(n, -1, dtype=np.int64)
    sep_local[sep_global] = np.arange(sep_global.size)
    kind = np.zeros(n, dtype=np.int64)      # 1 interior, 2 separator, 3 vehicle
    for first in bay_first:
        kind[first:first + n_interior] += 1
    kind[sep_global] += 2
    kind[vehicle] += 3
    if np.any((kind == 0) | (kind > 3)) or np.unique(sep_global).size != sep_global.size:
        raise ValueError('the interiors, separators and vehicle must split the unknowns')
    if a[vehicle][:, np.flatnonzero(kind != 3)].nnz:
        raise ValueError('the vehicle is coupled to the track')

    a_ii = a_si = None
    schur = sp.lil_matrix(a[sep_global][:, sep_global])
    for b, first in enumerate(bay_first):
        rows = np.arange(first, first + n_interior)
        block_rows = a[rows]
        outside = np.setdiff1d(block_rows.indices, np.concatenate([rows, bay_ends[b]]))
        if outside.size:
            raise ValueError(f'bay {b} interior is coupled beyond the rail nodes at its ends')
        a_ii_b = block_rows[:, rows].toarray()
        a_si_b = block_rows[:, bay_ends[b]].toarray().T
        if a_ii is None:
            a_ii, a_si = a_ii_b, a_si_b
            w = np.linalg.solve(a_ii, a_si.T) if n_interior else np.zeros((0, 4))
            correction = a_si @ w
        elif not (np.array_equal(a_ii, a_ii_b) and np.array_equal(a_si, a_si_b)):
            raise ValueError(f'bay {b} differs from bay 0: the bays must be uniform')
        ends = sep_local[bay_ends[b]]
        schur[np.ix_(ends, ends)] = schur[np.ix_(ends, ends)].toarray() - correction
    if a_ii is None:
        a_ii, a_si, w = (np.zeros((n_interior, n_interior)), np.zeros((4, n_interior)),
                         np.zeros((n_interior, 4)))
    band_lower, band_upper, band_dinv = _band_ldl(a_ii)
    si_end, si_int = np.nonzero(a_si)

    local_blocks = [sep_local[row] for row in sep_dofs]
    return Substructure(bay_first=int(bay_first[0]) if n_bays else 0, bay_stride=stride,
                        n_bays=n_bays,
                        band_lower=band_lower, band_upper=band_upper, band_dinv=band_dinv,
                        si_end=si_end.astype(np.int64), si_int=si_int.astype(np.int64),
                        si_val=a_si[si_end, si_int].copy(), w=np.ascontiguousarray(w),
                        sep_dofs=sep_dofs,
                        schur=twisted_factor(schur.tocsr(), local_blocks), vehicle=vehicle,
                        vehicle_inv=np.linalg.inv(a[vehicle][:, vehicle].toarray()))


#: half-bandwidth of a bay's interior (a beam: two unknowns a node)
BAND = 3


def _band_ldl(matrix):
    """Return the band of L by rows and by columns, and 1 / D, of ``matrix`` = L D L^T.

    ``lower[k, j] = L[k, k-1-j]`` and ``upper[k, j] = L[k+1+j, k]``, zero
    outside the matrix: the band of the Cholesky factor is that of the
    matrix (no fill), at most ``BAND`` wide.
    """
    n = matrix.shape[0]
    rows, cols = np.nonzero(matrix)
    if n and np.max(np.abs(rows - cols)) > BAND:
        raise ValueError(f'the bay interior is wider than a band of {BAND}')
    chol = np.linalg.cholesky(matrix) if n else np.zeros((0, 0))
    diag = np.diag(chol).copy()
    unit = chol / diag
    lower = np.zeros((n, BAND))
    upper = np.zeros((n, BAND))
    for k in range(n):
        for j in range(BAND):
            if k - 1 - j >= 0:
                lower[k, j] = unit[k, k - 1 - j]
            if k + 1 + j < n:
                upper[k, j] = unit[k + 1 + j, k]
    return lower, upper, 1.0 / diag ** 2


class SolveWork(NamedTuple):
    """Scratch arrays of ``solve`` (one set per caller)."""

    y_int: np.ndarray       # (BAND + n_int + BAND, n_bays) the interiors by bay, zero-padded
    ends: np.ndarray        # (4, n_bays) x_S at each bay's ends
    sep_rhs: np.ndarray     # (WIDTH, n_sleepers) the condensed right-hand side, by sleeper
    sep_work: np.ndarray    # (WIDTH, n_sleepers)
    sep_x: np.ndarray       # (n_sleepers, WIDTH) x_S, by sleeper


@numba.njit(cache=True, nogil=True)
def solve_work(sub):
    """Allocate the scratch arrays of ``solve`` for ``sub``."""
    n_int = sub.w.shape[0]
    n_blocks = sub.sep_dofs.shape[0]
    return SolveWork(np.zeros((n_int + 2 * BAND, sub.n_bays)), np.zeros((4, sub.n_bays)),
                     np.zeros((WIDTH, n_blocks)), np.zeros((WIDTH, n_blocks)),
                     np.zeros((n_blocks, WIDTH)))


#: unsigned indices: numba checks signed ones for wrap-around (a negative index
#: counts from the end), and that check keeps the loops from vectorising
_U1 = np.uint64(1)


@numba.njit(cache=True, nogil=True, fastmath={'contract'}, inline='always')
def solve(sub, rhs, out, work, bay_lo, bay_hi, sleeper_lo, sleeper_hi, keep_lo, keep_hi):
    """Solve A out = rhs for a right-hand side that lives between two places.

    ``rhs`` must be zero in the interiors of the bays outside
    ``bay_lo..bay_hi`` and on the sleepers' unknowns outside
    ``sleeper_lo..sleeper_hi`` (either range may be empty, lo > hi); the
    vehicle's part may be anything.  ``out`` is written for the sleepers
    ``keep_lo..keep_hi`` (at least those the right-hand side reaches), the
    bays between them and the vehicle.  ``0, n_bays - 1, 0, n_sleepers - 1,
    0, n_sleepers - 1`` is the general solve, which writes every entry.
    """
    n_bays = sub.n_bays
    n_int = sub.w.shape[0]
    n_blocks = sub.sep_dofs.shape[0]
    lo = min(max(bay_lo, 0), n_bays)
    hi = max(min(bay_hi + 1, n_bays), lo)   # the bays lo..hi-1 have a right-hand side
    y, ends, r = work.y_int, work.ends, work.sep_rhs
    if sleeper_lo <= sleeper_hi and hi > lo:    # the sleepers the right-hand side reaches
        first, last = min(sleeper_lo, lo), max(sleeper_hi, hi)    # once condensed
    elif sleeper_lo <= sleeper_hi:
        first, last = sleeper_lo, sleeper_hi
    elif hi > lo:
        first, last = lo, hi
    else:
        first, last = 0, 0
    first = min(max(first, 0), n_blocks - 1)
    last = min(max(last, first), n_blocks - 1)
    kept_lo = max(min(keep_lo, first), 0)   # the sleepers and bays written
    kept_hi = min(max(keep_hi, last), n_blocks - 1)
    f0 = np.uint64(sub.bay_first)
    stride = np.uint64(sub.bay_stride)
    for k in range(n_int):                  # the bays without a right-hand side: y_I = 0
        row = BAND + k
        for bb in range(kept_lo, lo):
            y[row, np.uint64(bb)] = 0.0
        for bb in range(hi, kept_hi):
            y[row, np.uint64(bb)] = 0.0
    for i in range(WIDTH):
        for jj in range(first, last + 1):
            j = np.uint64(jj)
            r[i, j] = rhs[sub.sep_dofs[j, i]]
    for k in range(n_int):                  # y_I = A_II^-1 b_I for the bays lo..hi-1:
        row = BAND + k                      # L, forward
        l1, l2, l3 = sub.band_lower[k, 0], sub.band_lower[k, 1], sub.band_lower[k, 2]
        base = f0 + np.uint64(k)
        for bb in range(lo, hi):
            b = np.uint64(bb)
            y[row, b] = (rhs[base + b * stride] - l1 * y[row - 1, b] - l2 * y[row - 2, b]
                         - l3 * y[row - 3, b])
    for k in range(n_int - 1, -1, -1):      # D, then L^T, backward
        row = BAND + k
        dk = sub.band_dinv[k]
        u1, u2, u3 = sub.band_upper[k, 0], sub.band_upper[k, 1], sub.band_upper[k, 2]
        for bb in range(lo, hi):
            b = np.uint64(bb)
            y[row, b] = (y[row, b] * dk - u1 * y[row + 1, b] - u2 * y[row + 2, b]
                         - u3 * y[row + 3, b])
    for e in range(sub.si_val.shape[0]):    # b_S -= A_SI y_I: end c of bay b is
        c = sub.si_end[e]                   # unknown c % 2 of sleeper b + c // 2
        v = sub.si_val[e]
        row = BAND + sub.si_int[e]
        i = c % 2
        shift = np.uint64(c // 2)
        for bb in range(lo, hi):
            b = np.uint64(bb)
            r[i, b + shift] -= v * y[row, b]
    twisted_solve(sub.schur, r, work.sep_work, work.sep_x, first, last, (first + last) // 2,
                  kept_lo, kept_hi)
    x = work.sep_x
    for j in range(kept_lo, kept_hi + 1):
        for i in range(WIDTH):
            out[sub.sep_dofs[j, i]] = x[j, i]
    nv = sub.vehicle.shape[0]
    for i in range(nv):
        s = 0.0
        for k in range(nv):
            s += sub.vehicle_inv[i, k] * rhs[sub.vehicle[k]]
        out[sub.vehicle[i]] = s
    for bb in range(kept_lo, kept_hi):      # x_I = y_I - W x_S
        b = np.uint64(bb)
        ends[0, b] = x[b, 0]
        ends[1, b] = x[b, 1]
        ends[2, b] = x[b + _U1, 0]
        ends[3, b] = x[b + _U1, 1]
    for k in range(n_int):
        row = BAND + k
        w0, w1, w2, w3 = sub.w[k, 0], sub.w[k, 1], sub.w[k, 2], sub.w[k, 3]
        base = f0 + np.uint64(k)
        for bb in range(kept_lo, kept_hi):
            b = np.uint64(bb)
            out[base + b * stride] = (y[row, b] - w0 * ends[0, b] - w1 * ends[1, b]
                                      - w2 * ends[2, b] - w3 * ends[3, b])
