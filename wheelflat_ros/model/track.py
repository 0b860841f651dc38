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

"""Assembly of the linear part of Eq. 68: rail, pads, sleepers, ballast, vehicle.

Unknowns, all vertical and positive upwards (rotations in rad):

* rail: node i has ``w = 2 i`` and ``theta = 2 i + 1`` (free ends);
* sleeper j (0-based): ``sleeper = R + 4 j``, ballast masses 1..3 follow;
* vehicle: its unknowns come last (model.vehicle: m_bg1..m_bg4 for the
  quarter model, the wagon's fourteen for the wagon).

Per sleeper the vertical chain of Eqs. 15-19 is rail -(k_pad, c_pad)-
sleeper -(k_s01, c_s01)- ballast 1 -(k_s12)- ballast 2 -(k_s23)- ballast 3
-(k_s34)- ground; neighbouring sleepers are coupled by the shear elements
k_s11, k_s22, k_s33 (and dampers) between equal ballast layers (Appendix 1).
The vehicle is the chain of Appendix 2 or the wagon (model.vehicle).  Pads
of voided sleepers are left out here: they are unilateral and enter as
nonlinear forces.
"""

from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from .rail import element_matrices
from .vehicle import Vehicle, vehicle_of


class Layout(NamedTuple):
    """Where every unknown sits in the global vectors."""

    n_nodes: int
    n_elements: int
    n_sleepers: int
    elements_per_bay: int
    element_length: float
    first_sleeper_dof: int
    first_vehicle_dof: int
    n_dofs: int

    def rail_w(self, node):
        """Global index of the displacement of rail node ``node``."""
        return 2 * node

    def sleeper(self, j):
        """Global index of sleeper j (0-based)."""
        return self.first_sleeper_dof + 4 * j

    def ballast(self, j, layer):
        """Global index of ballast mass ``layer`` (1..3) under sleeper j."""
        return self.first_sleeper_dof + 4 * j + layer

    def vehicle(self, i):
        """Global index of the vehicle's unknown i (model.vehicle)."""
        return self.first_vehicle_dof + i

    def sleeper_node(self, j):
        """Rail node above sleeper j."""
        return j * self.elements_per_bay


def make_layout(p, n_vehicle=4):
    """Unknown numbering for the parameter set ``p`` and a vehicle of ``n_vehicle`` unknowns."""
    n_el = (p['n_sleepers'] - 1) * p['elements_per_bay']
    n_nodes = n_el + 1
    first_sleeper = 2 * n_nodes
    first_vehicle = first_sleeper + 4 * p['n_sleepers']
    return Layout(n_nodes, n_el, p['n_sleepers'], p['elements_per_bay'],
                  p['sleeper_spacing_m'] / p['elements_per_bay'],
                  first_sleeper, first_vehicle, first_vehicle + n_vehicle)


class _Triplets:
    """COO triplets of one global matrix."""

    def __init__(self):
        self.rows, self.cols, self.vals = [], [], []

    def block(self, dofs, matrix):
        for a, i in enumerate(dofs):
            for b, j in enumerate(dofs):
                self.rows.append(i)
                self.cols.append(j)
                self.vals.append(matrix[a, b])

    def link(self, i, j, value):
        """Element of ``value`` between unknowns i and j (j < 0: ground)."""
        self.rows.append(i)
        self.cols.append(i)
        self.vals.append(value)
        if j >= 0:
            self.rows += [j, i, j]
            self.cols += [j, j, i]
            self.vals += [value, -value, -value]

    def diag_at(self, i, j, value):
        self.rows.append(i)
        self.cols.append(j)
        self.vals.append(value)

    def diag(self, i, value):
        self.rows.append(i)
        self.cols.append(i)
        self.vals.append(value)

    def csr(self, n):
        matrix = sp.csr_matrix((self.vals, (self.rows, self.cols)), shape=(n, n))
        matrix.eliminate_zeros()     # e.g. the rail blocks of C when alpha = beta = 0
        matrix.sort_indices()
        return matrix


class Assembled(NamedTuple):
    """Linear matrices of the whole system and its constant load."""

    layout: Layout
    mass: sp.csr_matrix
    damping: sp.csr_matrix
    stiffness: sp.csr_matrix
    gravity_load: np.ndarray     # F(t) of Eq. 68: weights, N
    vehicle_weight: float        # total weight of the vehicle, N
    rail_element_mass: np.ndarray   # M_e of Eq. 8, the same for every element
    point_mass: np.ndarray       # the lumped masses (sleepers, ballast, vehicle), kg
    vehicle: Vehicle             # the vehicle in its own unknowns (model.vehicle)


def rail_bending_stiffness(p):
    """Bending stiffness E_R J_yR of the rail [N m^2] (Eq. 4)."""
    return p['rail_youngs_modulus_gpa'] * 1e9 * p['rail_second_moment_m4']


def assemble(p, vehicle=None):
    """Assemble M, C, K and the weight vector for ``p`` (and ``vehicle``: vehicle_of(p))."""
    vehicle = vehicle_of(p) if vehicle is None else vehicle
    lay = make_layout(p, vehicle.mass.shape[0])
    mass, damp, stiff = _Triplets(), _Triplets(), _Triplets()
    g = p['gravity_mps2']
    load = np.zeros(lay.n_dofs)

    # rail: Eqs. 1-14
    bending = rail_bending_stiffness(p)
    mass_per_length = p['rail_density_kg_m3'] * p['rail_area_m2']
    me, ke = element_matrices(lay.element_length, bending, mass_per_length,
                              p['rail_axial_force_kn'] * 1e3)
    ce = p['rail_rayleigh_alpha_per_s'] * me + p['rail_rayleigh_beta_s'] * ke
    for e in range(lay.n_elements):
        dofs = (2 * e, 2 * e + 1, 2 * e + 2, 2 * e + 3)
        mass.block(dofs, me)
        stiff.block(dofs, ke)
        damp.block(dofs, ce)
        if p['track_self_weight']:    # Eq. 11, consistent nodal loads
            le = lay.element_length
            load[list(dofs)] -= mass_per_length * g * le * np.array(
                [0.5, le / 12.0, 0.5, -le / 12.0])

    # pads, sleepers and ballast: Eqs. 15-23, Appendix 1
    voided = {j - 1 for j in p['voided_sleepers']}
    k = {name: p[name + '_mn_m'] * 1e6 for name in
         ('k_s01', 'k_s12', 'k_s23', 'k_s34', 'k_s11', 'k_s22', 'k_s33')}
    c = {name: p[name + '_kns_m'] * 1e3 for name in
         ('c_s01', 'c_s12', 'c_s23', 'c_s34', 'c_s11', 'c_s22', 'c_s33')}
    track_masses = (p['sleeper_mass_kg'], p['ballast_mass_1_kg'],
                    p['ballast_mass_2_kg'], p['ballast_mass_3_kg'])
    for j in range(lay.n_sleepers):
        rail = lay.rail_w(lay.sleeper_node(j))
        sl, b1, b2, b3 = (lay.sleeper(j), lay.ballast(j, 1), lay.ballast(j, 2),
                          lay.ballast(j, 3))
        if j not in voided:
            stiff.link(rail, sl, p['pad_stiffness_mn_m'] * 1e6)
            damp.link(rail, sl, p['pad_damping_kns_m'] * 1e3)
        for (lo, hi, name) in ((sl, b1, 's01'), (b1, b2, 's12'), (b2, b3, 's23'),
                               (b3, -1, 's34')):
            stiff.link(lo, hi, k['k_' + name])
            damp.link(lo, hi, c['c_' + name])
        for dof, m in zip((sl, b1, b2, b3), track_masses):
            mass.diag(dof, m)
            if p['track_self_weight']:
                load[dof] -= m * g
        if j + 1 < lay.n_sleepers:
            for layer in (1, 2, 3):
                name = f's{layer}{layer}'
                stiff.link(lay.ballast(j, layer), lay.ballast(j + 1, layer),
                           k['k_' + name])
                damp.link(lay.ballast(j, layer), lay.ballast(j + 1, layer),
                          c['c_' + name])

    # vehicle: Appendix 2 (Eqs. A.2.1-A.2.4), or the wagon (model.vehicle)
    f = lay.first_vehicle_dof
    for i in range(vehicle.mass.shape[0]):
        mass.diag(f + i, vehicle.mass[i, i])
        load[f + i] += vehicle.load[i]
        for j in range(vehicle.mass.shape[0]):
            if vehicle.stiffness[i, j] != 0.0:
                stiff.diag_at(f + i, f + j, vehicle.stiffness[i, j])
            if vehicle.damping[i, j] != 0.0:
                damp.diag_at(f + i, f + j, vehicle.damping[i, j])

    n = lay.n_dofs
    point_mass = np.zeros(n)
    for i, dof in enumerate(mass.rows):
        if dof >= lay.first_sleeper_dof:
            point_mass[dof] += mass.vals[i]
    return Assembled(lay, mass.csr(n), damp.csr(n), stiff.csr(n), load,
                     vehicle.weight, me, point_mass, vehicle)
