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

"""Twisted block-tridiagonal solve (block Thomas from both ends) on small blocks.

For a symmetric block-tridiagonal matrix with diagonal blocks A_jj and
couplings B_j = A_j,j-1 (j = 0..N-1), eliminating from the left and from
the right,

    S_0 = A_00,          S_j = A_jj - B_j S_j-1^-1 B_j^T,
    R_N-1 = A_N-1,N-1,   R_j = A_jj - B_j+1^T R_j+1^-1 B_j+1,
    T_j = A_jj - B_j S_j-1^-1 B_j^T - B_j+1^T R_j+1^-1 B_j+1,

a solve meeting at block k (the twist) is

    d_j = S_j^-1 b_j - (S_j^-1 B_j) d_j-1                  j < k,
    d_j = R_j^-1 b_j - (R_j^-1 B_j+1^T) d_j+1              j > k,
    x_k = T_k^-1 b_k - (T_k^-1 B_k) d_k-1 - (T_k^-1 B_k+1^T) d_k+1,
    x_j = d_j - (S_j^-1 B_j+1^T) x_j+1                     j < k,
    x_j = d_j - (R_j^-1 B_j) x_j-1                         j > k.

A right-hand side that is zero outside
blocks first..last needs no forward work outside them: with the twist at
``last``, the solution beyond it only propagates outwards.  That is the
solve of the contact forces, which sit under the wheel.

The products S_j^-1 b_j (and R, T) do not depend on each other: they are
computed for a run of blocks at once, block index innermost.  The couplings
go through a few unknowns (the solver.substructure separators share the
rail node and the ballast), so only their columns are kept, and a block's
unknowns are held in six registers (``WIDTH``: a sleeper's column).
"""

from typing import NamedTuple, Sequence

import numba
import numpy as np
import scipy.sparse as sp

#: the most unknowns a block can have (the sweeps are written out for it)
WIDTH = 6


class TwistedFactor(NamedTuple):
    """The twisted block factor; every block is padded to ``WIDTH`` unknowns.

    ``*_inv`` are (WIDTH, WIDTH, n_blocks) with [i, k, j] the (i, k) entry
    of block j's inverse; the couplings are (n_blocks, n_c, WIDTH): column c
    of block j's matrix, transposed, for the unknown ``prev_cols[j, c]`` of
    block j-1 or ``next_cols[j, c]`` of block j+1 (index 0 and zero data pad).
    """

    prev_cols: np.ndarray   # (n_blocks, n_c) unknowns of block j-1 that B_j reaches
    next_cols: np.ndarray   # (n_blocks, n_c) unknowns of block j+1 that B_j+1^T reaches
    left_inv: np.ndarray    # S_j^-1
    left_prev: np.ndarray   # S_j^-1 B_j
    left_next: np.ndarray   # S_j^-1 B_j+1^T
    right_inv: np.ndarray   # R_j^-1
    right_prev: np.ndarray  # R_j^-1 B_j
    right_next: np.ndarray  # R_j^-1 B_j+1^T
    twist_inv: np.ndarray   # T_j^-1
    twist_prev: np.ndarray  # T_j^-1 B_j
    twist_next: np.ndarray  # T_j^-1 B_j+1^T


def twisted_factor(matrix: sp.spmatrix, blocks: Sequence[np.ndarray]) -> TwistedFactor:
    """Factor ``matrix`` over the consecutive ``blocks`` of unknowns.

    Raises ValueError if a block has more than ``WIDTH`` unknowns or the
    matrix couples blocks that are not neighbours.
    """
    a = sp.csr_matrix(matrix)
    n = len(blocks)
    if max(len(b) for b in blocks) > WIDTH:
        raise ValueError(f'a block has more than {WIDTH} unknowns')
    which = np.full(a.shape[0], -1, dtype=np.int64)
    for j, b in enumerate(blocks):
        which[b] = j
    if np.any(which < 0):
        raise ValueError('the blocks must cover every unknown')
    coo = a.tocoo()
    if np.any(np.abs(which[coo.row] - which[coo.col]) > 1):
        raise ValueError('the matrix is not block-tridiagonal over these blocks')

    def block(j, i):
        out = np.zeros((WIDTH, WIDTH))
        if 0 <= i < n:
            out[:len(blocks[j]), :len(blocks[i])] = a[blocks[j]][:, blocks[i]].toarray()
        return out

    diag = [block(j, j) for j in range(n)]
    for j in range(n):                      # padding: unit diagonal, decoupled
        for i in range(len(blocks[j]), WIDTH):
            diag[j][i, i] = 1.0
    low = [block(j, j - 1) for j in range(n)]      # B_j
    up = [block(j, j + 1) for j in range(n)]       # B_j+1^T
    s_inv, r_inv = [None] * n, [None] * n
    for j in range(n):
        s = diag[j] - (low[j] @ s_inv[j - 1] @ low[j].T if j > 0 else 0.0)
        s_inv[j] = np.linalg.inv(s)
    for j in range(n - 1, -1, -1):
        r = diag[j] - (up[j] @ r_inv[j + 1] @ up[j].T if j < n - 1 else 0.0)
        r_inv[j] = np.linalg.inv(r)
    t_inv = []
    for j in range(n):
        t = diag[j].copy()
        if j > 0:
            t -= low[j] @ s_inv[j - 1] @ low[j].T
        if j < n - 1:
            t -= up[j] @ r_inv[j + 1] @ up[j].T
        t_inv.append(np.linalg.inv(t))

    prev_keep = [np.flatnonzero(np.any(low[j] != 0.0, axis=0)) for j in range(n)]
    next_keep = [np.flatnonzero(np.any(up[j] != 0.0, axis=0)) for j in range(n)]
    n_c = max(1, max(k.size for k in prev_keep + next_keep))
    prev_cols = np.zeros((n, n_c), dtype=np.int64)
    next_cols = np.zeros((n, n_c), dtype=np.int64)
    for j in range(n):
        prev_cols[j, :prev_keep[j].size] = prev_keep[j]
        next_cols[j, :next_keep[j].size] = next_keep[j]

    def inverses(mats):
        return np.ascontiguousarray(np.stack(mats, axis=2))

    def couplings(mats, keep):
        out = np.zeros((n, n_c, WIDTH))
        for j in range(n):
            out[j, :keep[j].size] = mats[j][:, keep[j]].T
        return out

    return TwistedFactor(
        prev_cols=prev_cols, next_cols=next_cols,
        left_inv=inverses(s_inv),
        left_prev=couplings([s_inv[j] @ low[j] for j in range(n)], prev_keep),
        left_next=couplings([s_inv[j] @ up[j] for j in range(n)], next_keep),
        right_inv=inverses(r_inv),
        right_prev=couplings([r_inv[j] @ low[j] for j in range(n)], prev_keep),
        right_next=couplings([r_inv[j] @ up[j] for j in range(n)], next_keep),
        twist_inv=inverses(t_inv),
        twist_prev=couplings([t_inv[j] @ low[j] for j in range(n)], prev_keep),
        twist_next=couplings([t_inv[j] @ up[j] for j in range(n)], next_keep))


@numba.njit(cache=True, nogil=True, fastmath={'contract'}, inline='always')
def _products(inv, r_t, c_t, lo, hi):
    """c_j = inv_j r_j for the blocks lo..hi-1, block index innermost.

    The block index is unsigned: numba checks signed indices for
    wrap-around, and that check keeps the loop from vectorising.
    """
    for i in range(WIDTH):
        for jj in range(lo, hi):
            j = np.uint64(jj)
            c_t[i, j] = (inv[i, 0, j] * r_t[0, j] + inv[i, 1, j] * r_t[1, j]
                         + inv[i, 2, j] * r_t[2, j] + inv[i, 3, j] * r_t[3, j]
                         + inv[i, 4, j] * r_t[4, j] + inv[i, 5, j] * r_t[5, j])


@numba.njit(cache=True, nogil=True, fastmath={'contract'}, inline='always')
def _couple(a, coupling, cols, j, d, k):
    """Return a - sum_c coupling[j, c] d[k, cols[j, c]], for six unknowns."""
    a0, a1, a2, a3, a4, a5 = a
    for c in range(cols.shape[1]):
        x = d[k, cols[j, c]]
        a0 -= coupling[j, c, 0] * x
        a1 -= coupling[j, c, 1] * x
        a2 -= coupling[j, c, 2] * x
        a3 -= coupling[j, c, 3] * x
        a4 -= coupling[j, c, 4] * x
        a5 -= coupling[j, c, 5] * x
    return a0, a1, a2, a3, a4, a5


@numba.njit(cache=True, nogil=True, inline='always')
def _column(c_t, j):
    return c_t[0, j], c_t[1, j], c_t[2, j], c_t[3, j], c_t[4, j], c_t[5, j]


@numba.njit(cache=True, nogil=True, inline='always')
def _row(d, j):
    return d[j, 0], d[j, 1], d[j, 2], d[j, 3], d[j, 4], d[j, 5]


@numba.njit(cache=True, nogil=True, inline='always')
def _store(d, j, a):
    d[j, 0] = a[0]
    d[j, 1] = a[1]
    d[j, 2] = a[2]
    d[j, 3] = a[3]
    d[j, 4] = a[4]
    d[j, 5] = a[5]


@numba.njit(cache=True, nogil=True, fastmath={'contract'}, inline='always')
def twisted_solve(fac, r_t, c_t, d, first, last, twist, keep_lo, keep_hi):
    """Solve A x = r, given by blocks, where r is zero outside blocks ``first..last``.

    ``r_t`` (WIDTH, N) holds r by unknown then block (only blocks
    first..last are read); ``twist`` is the block where the sweeps meet
    (first <= twist <= last; 0, N-1 and N // 2 is the general solve).
    ``c_t`` (WIDTH, N) is scratch; x is written to ``d`` (N, WIDTH) for the
    blocks first..last and as far beyond as ``keep_lo..keep_hi`` reaches
    (0, N-1: all): row j holds block j's unknowns in the order they were
    given to ``twisted_factor``.
    """
    _products(fac.left_inv, r_t, c_t, first, twist)
    _products(fac.twist_inv, r_t, c_t, twist, twist + 1)
    _products(fac.right_inv, r_t, c_t, twist + 1, last + 1)
    if twist > first:                       # forward: first -> twist
        _store(d, first, _column(c_t, first))
    for j in range(first + 1, twist):
        _store(d, j, _couple(_column(c_t, j), fac.left_prev, fac.prev_cols, j, d, j - 1))
    if last > twist:                        # and last -> twist
        _store(d, last, _column(c_t, last))
    for j in range(last - 1, twist, -1):
        _store(d, j, _couple(_column(c_t, j), fac.right_next, fac.next_cols, j, d, j + 1))
    acc = _column(c_t, twist)
    if twist > first:
        acc = _couple(acc, fac.twist_prev, fac.prev_cols, twist, d, twist - 1)
    if last > twist:
        acc = _couple(acc, fac.twist_next, fac.next_cols, twist, d, twist + 1)
    _store(d, twist, acc)
    zero = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    for j in range(twist - 1, first - 1, -1):       # backward, outwards from the twist
        _store(d, j, _couple(_row(d, j), fac.left_next, fac.next_cols, j, d, j + 1))
    for j in range(first - 1, min(keep_lo, first) - 1, -1):
        _store(d, j, _couple(zero, fac.left_next, fac.next_cols, j, d, j + 1))
    for j in range(twist + 1, last + 1):
        _store(d, j, _couple(_row(d, j), fac.right_prev, fac.prev_cols, j, d, j - 1))
    for j in range(last + 1, max(keep_hi, last) + 1):
        _store(d, j, _couple(zero, fac.right_prev, fac.prev_cols, j, d, j - 1))
