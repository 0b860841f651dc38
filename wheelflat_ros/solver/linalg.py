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

"""Envelope (skyline) LDL^T of a sparse symmetric positive definite matrix.

The Newmark matrix of the track is constant, sparse and, with its unknowns
ordered along the track, narrow: row i of L is stored from its first nonzero
column ``first[i]`` to the diagonal.  Fill stays inside that envelope, so
the factor is computed once and each time step costs two triangular sweeps.
"""

from typing import NamedTuple

import numba
import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import reverse_cuthill_mckee


class Envelope(NamedTuple):
    """L D L^T of P A P^T; row i of L holds columns first[i]..i-1."""

    perm: np.ndarray      # new index -> old index
    first: np.ndarray     # first column of each row of L
    start: np.ndarray     # offset of row i in ``lower`` (n + 1 entries)
    lower: np.ndarray     # strictly lower part of L, row by row
    diag: np.ndarray      # D


def envelope_factor(matrix: sp.spmatrix, order=None) -> Envelope:
    """Factor inside the envelope of ``order`` (reverse Cuthill-McKee if None)."""
    a = sp.csr_matrix(matrix)
    if order is None:
        order = reverse_cuthill_mckee(a, symmetric_mode=True)
    perm = np.asarray(order, dtype=np.int64)
    pa = a[perm][:, perm].tocsr()
    pa.sort_indices()
    n = pa.shape[0]
    first = np.empty(n, dtype=np.int64)
    for i in range(n):
        cols = pa.indices[pa.indptr[i]:pa.indptr[i + 1]]
        first[i] = min(i, cols.min())
    start = np.zeros(n + 1, dtype=np.int64)
    start[1:] = np.cumsum(np.arange(n) - first)
    lower = np.zeros(start[-1])
    diag = np.zeros(n)
    _factor(pa.indptr, pa.indices.astype(np.int64), pa.data, first, start, lower, diag)
    if not np.all(diag > 0.0):
        raise np.linalg.LinAlgError('matrix is not positive definite')
    return Envelope(perm, first, start, lower, diag)


@numba.njit(cache=True)
def _factor(indptr, indices, data, first, start, lower, diag):
    n = diag.shape[0]
    for i in range(n):
        row = start[i] - first[i]          # lower[row + j] is L[i, j]
        for p in range(indptr[i], indptr[i + 1]):
            j = indices[p]
            if j < i:
                lower[row + j] = data[p]
            elif j == i:
                diag[i] = data[p]
        for j in range(first[i], i):
            rj = start[j] - first[j]
            k0 = max(first[i], first[j])
            s = lower[row + j]
            for k in range(k0, j):
                s -= lower[row + k] * diag[k] * lower[rj + k]
            lower[row + j] = s / diag[j]
        d = diag[i]
        for k in range(first[i], i):
            d -= lower[row + k] * lower[row + k] * diag[k]
        diag[i] = d


@numba.njit(cache=True, nogil=True)
def envelope_solve(env_perm, env_first, env_start, env_lower, env_diag, rhs, out, work):
    """Solve A out = rhs with the factor; ``work`` is scratch of length n."""
    n = env_diag.shape[0]
    for i in range(n):                      # L y = P b, then z = D^-1 y
        row = env_start[i] - env_first[i]
        s = rhs[env_perm[i]]
        for k in range(env_first[i], i):
            s -= env_lower[row + k] * work[k]
        work[i] = s
    for i in range(n):
        work[i] /= env_diag[i]
    for i in range(n - 1, -1, -1):          # L^T x = z, x = P^T out
        row = env_start[i] - env_first[i]
        x = work[i]
        out[env_perm[i]] = x
        for k in range(env_first[i], i):
            work[k] -= env_lower[row + k] * x
