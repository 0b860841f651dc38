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

"""The rail: two-node Hermite Euler-Bernoulli beam elements (Eqs. 1-14).

Element unknowns are ``[w1, theta1, w2, theta2]`` with ``theta = dw/dx``
(the paper's Eq. 2 takes theta = -dw/dx, which only flips the sign of the
rotation unknowns).  The matrices are integrated from the shape functions by
Gauss quadrature, exactly as the energy expressions read:

* bending (Eq. 4):       K1 = int EI N''^T N'' dx
* axial force (Eq. 5):   K2 = int F_a N'^T N' dx
* mass (Eq. 8):          M  = int rho A N^T N dx
* damping (Eq. 7):       C  = alpha M + beta (K1 + K2)

The continuous elastic foundation K3 of Eq. 6 is not used: the rail rests on
the discrete pads of the track model.
"""

import numba
import numpy as np

_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(4)   # exact to degree 7


def shape(xi, length):
    """Hermite shape functions N(xi) and their x-derivatives N', N''."""
    xi = np.asarray(xi, dtype=float)
    n = np.stack([1 - 3 * xi**2 + 2 * xi**3,
                  length * (xi - 2 * xi**2 + xi**3),
                  3 * xi**2 - 2 * xi**3,
                  length * (-xi**2 + xi**3)], axis=-1)
    dn = np.stack([(-6 * xi + 6 * xi**2) / length,
                   1 - 4 * xi + 3 * xi**2,
                   (6 * xi - 6 * xi**2) / length,
                   -2 * xi + 3 * xi**2], axis=-1)
    ddn = np.stack([(-6 + 12 * xi) / length**2,
                    (-4 + 6 * xi) / length,
                    (6 - 12 * xi) / length**2,
                    (-2 + 6 * xi) / length], axis=-1)
    return n, dn, ddn


def element_matrices(length, bending_stiffness, mass_per_length, axial_force):
    """Return (M, K) of one beam element: Eq. 8 and Eq. 9 with K3 = 0."""
    xi = 0.5 * (_GAUSS_X + 1.0)
    weight = 0.5 * _GAUSS_W * length          # dx = L dxi
    n, dn, ddn = shape(xi, length)
    mass = mass_per_length * np.einsum('q,qi,qj->ij', weight, n, n)
    k_bend = bending_stiffness * np.einsum('q,qi,qj->ij', weight, ddn, ddn)
    k_axial = axial_force * np.einsum('q,qi,qj->ij', weight, dn, dn)
    return mass, k_bend + k_axial


@numba.njit(cache=True, nogil=True, inline='always')
def shape_at(x, length, inv_length, n_elements, n, dn, ddn):
    """Locate x on the rail; fill N, N', N'' (x-derivatives) there.

    Returns the element holding x (clamped to the rail).  ``inv_length`` is
    1 / length, so the step kernel multiplies instead of dividing.
    """
    u = x * inv_length
    e = min(max(int(u), 0), n_elements - 1)
    xi = u - e
    xi2 = xi * xi
    xi3 = xi2 * xi
    inv2 = inv_length * inv_length
    n[0] = 1.0 - 3.0 * xi2 + 2.0 * xi3
    n[1] = length * (xi - 2.0 * xi2 + xi3)
    n[2] = 3.0 * xi2 - 2.0 * xi3
    n[3] = length * (xi3 - xi2)
    dn[0] = (6.0 * xi2 - 6.0 * xi) * inv_length
    dn[1] = 1.0 - 4.0 * xi + 3.0 * xi2
    dn[2] = (6.0 * xi - 6.0 * xi2) * inv_length
    dn[3] = 3.0 * xi2 - 2.0 * xi
    ddn[0] = (12.0 * xi - 6.0) * inv2
    ddn[1] = (6.0 * xi - 4.0) * inv_length
    ddn[2] = (6.0 - 12.0 * xi) * inv2
    ddn[3] = (6.0 * xi - 2.0) * inv_length
    return e


def shape_polynomials(length):
    """Coefficients (in powers of xi) of N, dN/dx and the products the contact needs.

    Returns (n (4, 4), dn (4, 4), n_n (4, 4, 7), n_dn (4, 4, 7)): ``n[a, p]``
    is the coefficient of xi^p in N_a, ``dn[a, p]`` that of dN_a/dx, and
    ``n_n[b, a, p]``, ``n_dn[b, a, p]`` those of N_b N_a and N_b dN_a/dx.
    With them the contact sums moments of xi over an element's points instead
    of evaluating and scattering shape functions point by point.
    """
    le = length
    n = np.array([[1.0, 0.0, -3.0, 2.0],
                  [0.0, le, -2.0 * le, le],
                  [0.0, 0.0, 3.0, -2.0],
                  [0.0, 0.0, -le, le]])
    dn = np.array([[0.0, -6.0 / le, 6.0 / le, 0.0],
                   [1.0, -4.0, 3.0, 0.0],
                   [0.0, 6.0 / le, -6.0 / le, 0.0],
                   [0.0, -2.0, 3.0, 0.0]])
    n_n = np.zeros((4, 4, 7))
    n_dn = np.zeros((4, 4, 7))
    for b in range(4):
        for a in range(4):
            n_n[b, a] = np.convolve(n[b], n[a])
            n_dn[b, a, :7] = np.convolve(n[b], dn[a])[:7]
    return n, dn, n_n, n_dn
