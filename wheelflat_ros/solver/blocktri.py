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

"""Block-tridiagonal solve of the constant Newmark matrix (block Thomas).

Grouped by bays along the track (a sleeper's column, its rail node and the
bay's interior rail nodes: 24 unknowns; the vehicle is a block of its own),
the Newmark matrix A is block-tridiagonal.  Factoring once,

    S_0 = A_00,   S_j = A_jj - A_j,j-1 S_j-1^-1 A_j-1,j,

and keeping S_j^-1 and S_j^-1 A_j,j+1, each solve is two sweeps of small
dense products on fixed-size (padded) blocks:

    d_j = S_j^-1 (b_j - A_j,j-1 d_j-1),   x_j = d_j - (S_j^-1 A_j,j+1) x_j+1.

The products are written as column updates (axpy) with the blocks stored
transposed, so the inner loops run over contiguous memory with a fixed
trip count: no data-dependent branches, and they vectorise (with fused
multiply-adds allowed; no other reordering of arithmetic).  On the paper's
mesh this takes a third of the time of an envelope LDL^T with the same
ordering, whose short rows of varying length stall the processor.
"""

from typing import NamedTuple, Sequence

import numba
import numpy as np
import scipy.sparse as sp


class BlockFactor(NamedTuple):
    """Block Thomas factor; every block is padded to ``width``."""

    dofs: np.ndarray        # (n_blocks, width) global unknowns, -1 = padding
    inv_diag_t: np.ndarray  # (n_blocks, width, width): S_j^-1, transposed
    lower_t: np.ndarray     # (n_blocks, n_low, width): nonzero columns of A_j,j-1
    upper_t: np.ndarray     # (n_blocks, n_up, width): nonzero columns of S_j^-1 A_j,j+1
    lower_cols: np.ndarray  # (n_blocks, n_low): which columns those are, -1 = none
    upper_cols: np.ndarray  # (n_blocks, n_up)


def block_factor(matrix: sp.spmatrix, blocks: Sequence[np.ndarray]) -> BlockFactor:
    """Factor ``matrix`` over the consecutive ``blocks`` of unknowns.

    Raises ValueError if the matrix couples blocks that are not neighbours.
    """
    a = sp.csr_matrix(matrix)
    n_blocks = len(blocks)
    width = max(len(b) for b in blocks)
    which = np.full(a.shape[0], -1, dtype=np.int64)
    for j, b in enumerate(blocks):
        which[b] = j
    if np.any(which < 0):
        raise ValueError('the blocks must cover every unknown')
    coo = a.tocoo()
    if np.any(np.abs(which[coo.row] - which[coo.col]) > 1):
        raise ValueError('the matrix is not block-tridiagonal over these blocks')
    dofs = np.full((n_blocks, width), -1, dtype=np.int64)
    inv_diag_t = np.zeros((n_blocks, width, width))
    lower_t = np.zeros((n_blocks, width, width))
    upper_t = np.zeros((n_blocks, width, width))
    s_inv_prev = None
    for j, b in enumerate(blocks):
        nb = len(b)
        dofs[j, :nb] = b
        s = a[b][:, b].toarray()
        if j > 0:
            prev = blocks[j - 1]
            low = a[b][:, prev].toarray()
            lower_t[j, :len(prev), :nb] = low.T
            s -= low @ s_inv_prev @ low.T
        s_inv = np.linalg.inv(s)
        inv_diag_t[j, :nb, :nb] = s_inv.T
        if j + 1 < n_blocks:
            up = a[b][:, blocks[j + 1]].toarray()
            upper_t[j, :len(blocks[j + 1]), :nb] = (s_inv @ up).T
        s_inv_prev = s_inv
    low_cols, low = _compact(lower_t)
    up_cols, up = _compact(upper_t)
    return BlockFactor(dofs, inv_diag_t, low, up, low_cols, up_cols)


def _compact(blocks_t):
    """Keep only the columns that are not all zero (the coupling is a few unknowns).

    A padded dense coupling would triple the factor's memory, and for long
    tracks push it out of the processor's cache.
    """
    n_blocks, width, _ = blocks_t.shape
    keep = [np.flatnonzero(np.any(blocks_t[j] != 0.0, axis=1)) for j in range(n_blocks)]
    n_keep = max(1, max(k.size for k in keep))
    cols = np.full((n_blocks, n_keep), -1, dtype=np.int64)
    data = np.zeros((n_blocks, n_keep, width))
    for j, k in enumerate(keep):
        cols[j, :k.size] = k
        data[j, :k.size] = blocks_t[j, k]
    return cols, data


@numba.njit(cache=True, nogil=True, fastmath={'contract'})
def block_solve(dofs, inv_diag_t, lower_t, upper_t, lower_cols, upper_cols, rhs, out, d, r):
    """Solve A out = rhs; ``d`` (n_blocks, width) and ``r`` (width) are scratch."""
    n_blocks, width = dofs.shape
    for j in range(n_blocks):
        for i in range(width):
            g = dofs[j, i]
            r[i] = rhs[g] if g >= 0 else 0.0
        for c in range(lower_cols.shape[1]):  # r -= A_j,j-1 d_j-1
            k = lower_cols[j, c]
            if k < 0:
                break
            dk = d[j - 1, k]
            col = lower_t[j, c]
            for i in range(width):
                r[i] -= col[i] * dk
        dj = d[j]
        for i in range(width):
            dj[i] = 0.0
        for k in range(width):                # d_j = S_j^-1 r
            rk = r[k]
            col = inv_diag_t[j, k]
            for i in range(width):
                dj[i] += col[i] * rk
    for j in range(n_blocks - 2, -1, -1):     # x_j = d_j - (S^-1 A_j,j+1) x_j+1
        dj = d[j]
        for c in range(upper_cols.shape[1]):
            k = upper_cols[j, c]
            if k < 0:
                break
            xk = d[j + 1, k]
            col = upper_t[j, c]
            for i in range(width):
                dj[i] -= col[i] * xk
    for j in range(n_blocks):
        for i in range(width):
            g = dofs[j, i]
            if g >= 0:
                out[g] = d[j, i]
