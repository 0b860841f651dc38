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


def hermite_coefficients(length):
    """Coefficients of the Hermite shape functions in powers of xi = x / L (Eq. 2).

    ``coef[a, p]`` is the coefficient of xi^p in N_a; every other form of the
    shape functions here (values, derivatives, products) is derived from it.
    """
    le = length
    return np.array([[1.0, 0.0, -3.0, 2.0],
                     [0.0, le, -2.0 * le, le],
                     [0.0, 0.0, 3.0, -2.0],
                     [0.0, 0.0, -le, le]])


def x_derivative(coef, length):
    """Coefficients of d/dx of the polynomials ``coef`` in xi (d/dx = (1/L) d/dxi)."""
    out = np.zeros_like(coef)
    out[:, :-1] = coef[:, 1:] * np.arange(1, coef.shape[1]) / length
    return out


def shape(xi, length):
    """Hermite shape functions N(xi) and their x-derivatives N', N''."""
    n = hermite_coefficients(length)
    dn = x_derivative(n, length)
    powers = np.asarray(xi, dtype=float)[..., None] ** np.arange(4)
    return powers @ n.T, powers @ dn.T, powers @ x_derivative(dn, length).T


def element_matrices(length, bending_stiffness, mass_per_length, axial_force):
    """Return (M, K) of one beam element: Eq. 8 and Eq. 9 with K3 = 0."""
    xi = 0.5 * (_GAUSS_X + 1.0)
    weight = 0.5 * _GAUSS_W * length          # dx = L dxi
    n, dn, ddn = shape(xi, length)
    mass = mass_per_length * np.einsum('q,qi,qj->ij', weight, n, n)
    k_bend = bending_stiffness * np.einsum('q,qi,qj->ij', weight, ddn, ddn)
    k_axial = axial_force * np.einsum('q,qi,qj->ij', weight, dn, dn)
    return mass, k_bend + k_axial


@numba.njit(cache=True, nogil=True, fastmath={'contract'}, inline='always')
def element_cubics(poly_n, u, v, base):
    """Coefficients in xi of w and w_dot on the element whose unknowns start at ``base``.

    ``poly_n`` is the first table of ``shape_polynomials``; w = sum_a N_a u_a.
    """
    c0 = c1 = c2 = c3 = 0.0
    d0 = d1 = d2 = d3 = 0.0
    for a in range(4):
        ua = u[base + a]
        va = v[base + a]
        c0 += poly_n[a, 0] * ua
        c1 += poly_n[a, 1] * ua
        c2 += poly_n[a, 2] * ua
        c3 += poly_n[a, 3] * ua
        d0 += poly_n[a, 0] * va
        d1 += poly_n[a, 1] * va
        d2 += poly_n[a, 2] * va
        d3 += poly_n[a, 3] * va
    return c0, c1, c2, c3, d0, d1, d2, d3


@numba.njit(cache=True, nogil=True, fastmath={'contract'}, inline='always')
def rail_displacement_at(poly_n, u, x, element_length, n_elements):
    """Rail displacement w(x) from the global unknowns ``u`` (x clamped to the rail)."""
    xu = x / element_length
    e = min(max(int(xu), 0), n_elements - 1)
    c0, c1, c2, c3, _, _, _, _ = element_cubics(poly_n, u, u, 2 * e)
    xi = xu - e
    return ((c3 * xi + c2) * xi + c1) * xi + c0


@numba.njit(cache=True, nogil=True, fastmath={'contract'}, inline='always')
def element_shear(poly_n, u, e, bending_stiffness, element_length):
    """Shear force EI w''' on rail element ``e`` (w''' is constant on a Hermite cubic).

    The sign is that of d/dx of the bending moment EI w'': across a rail
    segment free of wheels it grows by the pad forces in it (compression
    positive) less the segment's inertia, for EI w'''' = q - rho A w_tt.
    """
    c3 = 0.0
    for a in range(4):
        c3 += poly_n[a, 3] * u[2 * e + a]
    return 6.0 * bending_stiffness * c3 / (element_length * element_length * element_length)


def bridge_elements(x, element_length, n_elements):
    """Return the two rail elements whose shear a bridge at ``x`` reads, as (n, 2).

    Inside an element, that element twice; on a node (within 1e-9 of an
    element), the elements on either side, whose mean is then the bridge's
    reading (the shear jumps at a node by its nodal load).
    """
    out = np.zeros((len(x), 2), dtype=np.int64)
    for i, xb in enumerate(x):
        xu = xb / element_length
        node = int(round(xu))
        if abs(xu - node) <= 1e-9:
            out[i] = (max(node - 1, 0), min(node, n_elements - 1))
        else:
            e = min(max(int(xu), 0), n_elements - 1)
            out[i] = (e, e)
    return out


def shape_polynomials(length):
    """Coefficients (in powers of xi) of N, dN/dx and the products the contact needs.

    Returns (n (4, 4), dn (4, 4), n_n (4, 4, 7), n_dn (4, 4, 7)): ``n[a, p]``
    is the coefficient of xi^p in N_a, ``dn[a, p]`` that of dN_a/dx, and
    ``n_n[b, a, p]``, ``n_dn[b, a, p]`` those of N_b N_a and N_b dN_a/dx.
    With them the contact sums moments of xi over an element's points instead
    of evaluating and scattering shape functions point by point.
    """
    n = hermite_coefficients(length)
    dn = x_derivative(n, length)
    n_n = np.zeros((4, 4, 7))
    n_dn = np.zeros((4, 4, 7))
    for b in range(4):
        for a in range(4):
            n_n[b, a] = np.convolve(n[b], n[a])
            n_dn[b, a, :7] = np.convolve(n[b], dn[a])[:7]
    return n, dn, n_n, n_dn
