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

"""Block-tridiagonal solve (block Thomas) on small blocks.

For a symmetric block-tridiagonal matrix with diagonal blocks A_jj and
couplings A_j,j-1, factoring once

    S_0 = A_00,   S_j = A_jj - A_j,j-1 S_j-1^-1 A_j-1,j,

and keeping S_j^-1, L_j = S_j^-1 A_j,j-1 and U_j = S_j^-1 A_j,j+1, a solve
is

    c_j = S_j^-1 b_j,   d_j = c_j - L_j d_j-1,   x_j = d_j - U_j x_j+1.

The products c_j do not depend on each other: they are computed for all
blocks at once, block index innermost, as vector operations.  What is left
to the two sweeps, whose steps wait for each other, is the couplings:
a few unknowns (the solver.substructure separators share the rail node and
the ballast), so only their columns of L_j and U_j are kept, and a block's
unknowns are held in six registers (``WIDTH``: a sleeper's column).
"""

from typing import NamedTuple, Sequence

import numba
import numpy as np
import scipy.sparse as sp

#: the most unknowns a block can have (the sweeps are written out for it)
WIDTH = 6

class BlockFactor(NamedTuple):
    """Block Thomas factor; every block is padded to ``WIDTH`` unknowns."""

    dofs: np.ndarray        # (n_blocks, width) unknowns of each block, -1 = padding
    inv_diag: np.ndarray    # (width, width, n_blocks): S_j^-1[i, k] at [i, k, j]
    lower_t: np.ndarray     # (n_blocks, n_low, width): the nonzero columns of L_j
    upper_t: np.ndarray     # (n_blocks, n_up, width): the nonzero columns of U_j
    lower_cols: np.ndarray  # (n_blocks, n_low): which columns those are (0 with zero data)
    upper_cols: np.ndarray  # (n_blocks, n_up)


def block_factor(matrix: sp.spmatrix, blocks: Sequence[np.ndarray]) -> BlockFactor:
    """Factor ``matrix`` over the consecutive ``blocks`` of unknowns.

    Raises ValueError if a block has more than ``WIDTH`` unknowns or the
    matrix couples blocks that are not neighbours.
    """
    a = sp.csr_matrix(matrix)
    n_blocks = len(blocks)
    width = WIDTH
    if max(len(b) for b in blocks) > width:
        raise ValueError(f'a block has more than {width} unknowns')
    which = np.full(a.shape[0], -1, dtype=np.int64)
    for j, b in enumerate(blocks):
        which[b] = j
    if np.any(which < 0):
        raise ValueError('the blocks must cover every unknown')
    coo = a.tocoo()
    if np.any(np.abs(which[coo.row] - which[coo.col]) > 1):
        raise ValueError('the matrix is not block-tridiagonal over these blocks')
    dofs = np.full((n_blocks, width), -1, dtype=np.int64)
    inv_diag = np.zeros((width, width, n_blocks))
    lower = np.zeros((n_blocks, width, width))
    upper = np.zeros((n_blocks, width, width))
    s_inv_prev = None
    for j, b in enumerate(blocks):
        nb = len(b)
        dofs[j, :nb] = b
        s = a[b][:, b].toarray()
        low = None
        if j > 0:
            prev = blocks[j - 1]
            low = a[b][:, prev].toarray()
            s -= low @ s_inv_prev @ low.T
        s_inv = np.linalg.inv(s)
        inv_diag[:nb, :nb, j] = s_inv
        if low is not None:
            lower[j, :low.shape[1], :nb] = (s_inv @ low).T
        if j + 1 < n_blocks:
            up = a[b][:, blocks[j + 1]].toarray()
            upper[j, :up.shape[1], :nb] = (s_inv @ up).T
        s_inv_prev = s_inv
    low_cols, low = _compact(lower)
    up_cols, up = _compact(upper)
    return BlockFactor(dofs, inv_diag, low, up, low_cols, up_cols)


def _compact(blocks):
    """Keep only the columns (rows, transposed) that are not all zero.

    The coupling of two blocks is through a few unknowns.

    Blocks with fewer such columns are padded with column 0 and zero data,
    so that the sweeps need no branches.
    """
    n_blocks, width, _ = blocks.shape
    keep = [np.flatnonzero(np.any(blocks[j] != 0.0, axis=1)) for j in range(n_blocks)]
    n_keep = max(1, max(k.size for k in keep))
    cols = np.zeros((n_blocks, n_keep), dtype=np.int64)
    data = np.zeros((n_blocks, n_keep, width))
    for j, k in enumerate(keep):
        cols[j, :k.size] = k
        data[j, :k.size] = blocks[j][k]
    return cols, data


@numba.njit(cache=True, nogil=True, fastmath={'contract'})
def block_solve(fac, rhs, out, d, work, first):
    """Solve A out = rhs, where ``rhs`` is zero in the blocks before ``first``.

    ``fac`` is a BlockFactor; ``d`` (n_blocks, width) and ``work`` (2,
    width, n_blocks) are scratch.  The forward work starts at block
    ``first`` (0: the general solve).
    """
    n_blocks, width = fac.dofs.shape
    n_low = fac.lower_cols.shape[1]
    n_up = fac.upper_cols.shape[1]
    nb = n_blocks - first
    b_t = work[0]                           # b_j and c_j, by unknown then block
    c_t = work[1]
    for i in range(width):
        row = b_t[i, first:]
        dofs = fac.dofs[first:, i]
        for j in range(nb):
            g = dofs[j]
            row[j] = rhs[g] if g >= 0 else 0.0
    b0, b1, b2 = b_t[0, first:], b_t[1, first:], b_t[2, first:]
    b3, b4, b5 = b_t[3, first:], b_t[4, first:], b_t[5, first:]
    for i in range(width):                  # c_j = S_j^-1 b_j, all blocks at once
        acc = c_t[i, first:]
        s = fac.inv_diag[i]
        s0, s1, s2 = s[0, first:], s[1, first:], s[2, first:]
        s3, s4, s5 = s[3, first:], s[4, first:], s[5, first:]
        for j in range(nb):
            acc[j] = (s0[j] * b0[j] + s1[j] * b1[j] + s2[j] * b2[j] + s3[j] * b3[j]
                      + s4[j] * b4[j] + s5[j] * b5[j])
    for j in range(first):
        for i in range(width):
            d[j, i] = 0.0
    a0, a1, a2 = c_t[0, first], c_t[1, first], c_t[2, first]
    a3, a4, a5 = c_t[3, first], c_t[4, first], c_t[5, first]
    _store(d[first], a0, a1, a2, a3, a4, a5)
    for j in range(first + 1, n_blocks):    # d_j = c_j - L_j d_j-1
        a0, a1, a2 = c_t[0, j], c_t[1, j], c_t[2, j]
        a3, a4, a5 = c_t[3, j], c_t[4, j], c_t[5, j]
        prev = d[j - 1]
        for c in range(n_low):
            dk = prev[fac.lower_cols[j, c]]
            col = fac.lower_t[j, c]
            a0 -= col[0] * dk
            a1 -= col[1] * dk
            a2 -= col[2] * dk
            a3 -= col[3] * dk
            a4 -= col[4] * dk
            a5 -= col[5] * dk
        _store(d[j], a0, a1, a2, a3, a4, a5)
    for j in range(n_blocks - 2, -1, -1):   # x_j = d_j - U_j x_j+1
        dj = d[j]
        a0, a1, a2, a3, a4, a5 = dj[0], dj[1], dj[2], dj[3], dj[4], dj[5]
        nxt = d[j + 1]
        for c in range(n_up):
            xk = nxt[fac.upper_cols[j, c]]
            col = fac.upper_t[j, c]
            a0 -= col[0] * xk
            a1 -= col[1] * xk
            a2 -= col[2] * xk
            a3 -= col[3] * xk
            a4 -= col[4] * xk
            a5 -= col[5] * xk
        _store(dj, a0, a1, a2, a3, a4, a5)
    for j in range(n_blocks):
        for i in range(width):
            g = fac.dofs[j, i]
            if g >= 0:
                out[g] = d[j, i]


@numba.njit(inline='always')
def _store(dst, a0, a1, a2, a3, a4, a5):
    """Write a block's six values."""
    dst[0] = a0
    dst[1] = a1
    dst[2] = a2
    dst[3] = a3
    dst[4] = a4
    dst[5] = a5
