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

"""The compiled model: every constant array the step kernel reads.

``compile_model(params)`` turns a validated parameter set into a
:class:`Model`, an immutable bundle of plain arrays and numbers: the
assembled matrices M, C, K of Eq. 68 (CSR), the weights, the wheel-profile
table, the contact window and the pad tables.  It holds physics only: how a
solver partitions or packs these arrays is the solver's business
(solver.substructure, solver.integrator).  The mutable state lives in
``solver.step.State``.
"""

import math
from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from ..schema import contact_window_half_width_m, sound_wheel_point_stride
from .contact import equivalent_modulus
from .rail import bridge_elements, shape_polynomials
from .rail_surface import rail_surface, RailSurface
from .track import assemble, Layout, rail_bending_stiffness
from .wheel import dip_table, wheel_profile
from .window import window_directions


class Csr(NamedTuple):
    """A square sparse matrix in CSR form, as plain arrays numba can read."""

    indptr: np.ndarray
    indices: np.ndarray
    data: np.ndarray


def to_csr(matrix) -> Csr:
    """Return the Csr of a scipy sparse matrix."""
    m = sp.csr_matrix(matrix)
    return Csr(m.indptr.astype(np.int64), m.indices.astype(np.int64), m.data.copy())


def to_scipy(matrix: Csr) -> sp.csr_matrix:
    """Return a Csr as a scipy CSR matrix."""
    n = matrix.indptr.shape[0] - 1
    return sp.csr_matrix((matrix.data, matrix.indices, matrix.indptr), shape=(n, n))


class Model(NamedTuple):
    """Constant data of one parameter set (no time step in it)."""

    # sizes
    n_dofs: int
    n_nodes: int
    n_elements: int
    n_sleepers: int
    elements_per_bay: int        # rail elements between two sleepers
    first_sleeper: int           # global index of sleeper 1 (ballast masses follow it)
    element_length: float
    poly_n: np.ndarray           # shape functions as polynomials in xi (rail.py)
    poly_dn: np.ndarray
    poly_nn: np.ndarray
    poly_ndn: np.ndarray
    n_wheels: int
    contact_dofs: np.ndarray     # (W,) global index of each wheel's contact mass m_bg1
    axle_offsets: np.ndarray     # (W,) distance of each axle behind axle 1, m
    chain: np.ndarray            # (W, 4, n_vehicle): m_bg1..m_bg4 of each wheel (vehicle.py)
    first_vehicle: int
    # the linear part of Eq. 68
    mass: Csr
    damping: Csr
    stiffness: Csr
    rail_element_mass: np.ndarray   # M_e (4, 4) of every rail element
    point_mass: np.ndarray       # lumped masses by unknown (0 on the rail), kg
    load: np.ndarray             # weights (Eq. 68 F(t)), N
    vehicle_weight: float
    # pads
    pad_rail: np.ndarray         # global rail w of each sleeper
    pad_sleeper: np.ndarray      # global sleeper unknown
    pad_voided: np.ndarray       # 1 where the pad is unilateral
    pad_k: float
    pad_c: float
    void_gap: float
    void_rail: np.ndarray        # global unknowns of the voided pads
    void_sleeper: np.ndarray
    # the rail's running surface: its unevenness Delta Z (rail_surface.py)
    surface: RailSurface
    # the wheels (one profile table per distinct wheel) and the contact
    tables: np.ndarray           # (tables, TABLE_SIZE + 1) polar radius r(theta), uniform grid
    dips: np.ndarray             # (tables, cells + 1) smallest R0 - r per arc (wheel.dip_table)
    wheel_table: np.ndarray      # (W,) the table of each wheel
    flat_zone: np.ndarray        # (W,) |theta| beyond which r departs from R0 by <= ripple
    ripple: np.ndarray           # (W,) largest |r - R0| outside the flat's zone, m
    nominal_radius: float
    psi: np.ndarray              # directions of the window points
    sin_psi: np.ndarray
    cos_psi: np.ndarray
    window_half: float           # half-width of the window, m
    spacing: float               # nominal x spacing of the window points, m
    point_stride: np.ndarray     # (W,) int64: wheel w uses window points 0, n, 2n, ...
    kappa: float                 # Winkler bedding E_ekv / sqrt(2), N/m^2
    hertz_coef: float            # 4/3 E_ekv for the Hertz model, 0 otherwise
    exponent: float
    e_ekv: float
    damping_factor: float        # 3/4 (1 - e^2) / delta_max
    speed: float                 # V, m/s
    spin: float                  # Omega = V / R0
    head_height: float
    mu: float
    slip_scale: float
    flat_depth: np.ndarray       # (W,) depth of each wheel's flat, m (0: round)
    # the site's rail sensors (solver.record widths 'B' and 'A')
    bending_stiffness: float     # E_R J_yR of the rail, N m^2
    bridge_x: np.ndarray         # (B,) x of each shear bridge (a crib centre), m
    bridge_elements: np.ndarray  # (B, 2) the rail elements whose mean shear it reads
    accelerometer_x: np.ndarray  # (A,) x of each rail-foot accelerometer, m
    # the static support beyond the flexible section (model.section; trains only)
    support_on: int              # 1: wheels ramp between the rail and the support
    support_ramp: np.ndarray     # (4,) x where the entry ramp starts, ends; the exit's, m
    support_height: np.ndarray   # (W,) height c_j of the support under each wheel, m
    support_load: np.ndarray     # (W,) static load P_j of each wheel, N
    support_influence: np.ndarray   # (W, W) G(x_k - x_j) of the wheels that see each other


def compile_model(p, rail_profile=None, vehicle=None) -> Model:
    """Assemble and tabulate everything for the validated parameters ``p``.

    ``rail_profile`` is the measured unevenness that ``p['rail_profile_csv']``
    names, read once by the caller (measured_profile.read_profile_csv);
    ``vehicle`` replaces the vehicle of ``p['vehicle_model']`` (model.vehicle).
    """
    asm = assemble(p, vehicle)
    lay: Layout = asm.layout
    radius = p['wheel_radius_m']
    e_ekv = equivalent_modulus(p['rail_youngs_modulus_gpa'] * 1e9, p['rail_poisson_ratio'],
                               p['wheel_youngs_modulus_gpa'] * 1e9,
                               p['wheel_poisson_ratio'])
    hertz = p['contact_model'] == 'hertz'
    half = contact_window_half_width_m(p)
    if hertz:
        psi = np.zeros(1)
        exponent = 1.5
        spacing = 0.0
    else:
        psi = window_directions(half, p['contact_points'], radius)
        exponent = 1.0
        spacing = 2.0 * half / (p['contact_points'] - 1)
    voided = np.zeros(lay.n_sleepers, dtype=np.int64)
    for j in p['voided_sleepers']:
        voided[j - 1] = 1
    pad_rail = np.array([lay.rail_w(lay.sleeper_node(j)) for j in range(lay.n_sleepers)],
                        dtype=np.int64)
    pad_sleeper = np.array([lay.sleeper(j) for j in range(lay.n_sleepers)], dtype=np.int64)
    speed = p['speed_kmh'] / 3.6
    e = p['restitution_coefficient']
    wheels, wheel_table = wheel_profiles(p, asm.vehicle.contact_mass.size)
    poly = shape_polynomials(lay.element_length)
    vehicle = asm.vehicle
    bridge_x = crib_centres_m(p, p['shear_bridge_cribs'])
    return Model(
        n_dofs=lay.n_dofs, n_nodes=lay.n_nodes, n_elements=lay.n_elements,
        n_sleepers=lay.n_sleepers, elements_per_bay=lay.elements_per_bay,
        first_sleeper=lay.first_sleeper_dof, element_length=lay.element_length,
        poly_n=poly[0], poly_dn=poly[1], poly_nn=poly[2], poly_ndn=poly[3],
        n_wheels=int(vehicle.contact_mass.size),
        contact_dofs=lay.first_vehicle_dof + vehicle.contact_mass,
        axle_offsets=vehicle.axle_offsets.copy(), chain=vehicle.chain,
        first_vehicle=lay.first_vehicle_dof,
        mass=to_csr(asm.mass), damping=to_csr(asm.damping), stiffness=to_csr(asm.stiffness),
        rail_element_mass=asm.rail_element_mass,
        point_mass=asm.point_mass, load=asm.gravity_load,
        vehicle_weight=asm.vehicle_weight,
        pad_rail=pad_rail, pad_sleeper=pad_sleeper, pad_voided=voided,
        pad_k=p['pad_stiffness_mn_m'] * 1e6, pad_c=p['pad_damping_kns_m'] * 1e3,
        void_gap=p['void_gap_mm'] * 1e-3,
        void_rail=pad_rail[voided == 1].copy(), void_sleeper=pad_sleeper[voided == 1].copy(),
        surface=rail_surface(p, rail_profile),
        tables=np.stack([w.table for w in wheels]),
        dips=np.stack([dip_table(w.table, radius) for w in wheels]),
        wheel_table=wheel_table,
        flat_zone=np.array([wheels[i].zone for i in wheel_table]),
        ripple=np.array([wheels[i].ripple for i in wheel_table]),
        nominal_radius=radius, psi=psi, sin_psi=np.sin(psi), cos_psi=np.cos(psi),
        window_half=half, spacing=spacing,
        point_stride=point_strides(p, [wheels[i] for i in wheel_table], hertz),
        kappa=e_ekv / math.sqrt(2.0),
        hertz_coef=4.0 / 3.0 * e_ekv if hertz else 0.0, exponent=exponent, e_ekv=e_ekv,
        damping_factor=0.75 * (1.0 - e * e) / p['max_penetration_rate_mps'],
        speed=speed, spin=speed / radius,
        head_height=p['rail_head_height_mm'] * 1e-3, mu=p['friction_coefficient'],
        slip_scale=p['friction_slip_scale'],
        flat_depth=np.array([wheels[i].depth for i in wheel_table]),
        bending_stiffness=rail_bending_stiffness(p),
        bridge_x=bridge_x,
        bridge_elements=bridge_elements(bridge_x, lay.element_length, lay.n_elements),
        accelerometer_x=np.array(p['rail_accelerometer_positions_m'], dtype=np.float64),
        support_on=0, support_ramp=np.zeros(4),
        support_height=np.zeros(int(vehicle.contact_mass.size)),
        support_load=np.zeros(int(vehicle.contact_mass.size)),
        support_influence=np.zeros((int(vehicle.contact_mass.size),) * 2))


def point_strides(p, wheels, hertz):
    """Return the window-point stride of each wheel: sound_wheel_point_stride for a sound one.

    A wheel is sound when its profile is the nominal circle everywhere (no
    flat's zone, no ripple, no depth); the single point of the Hertz model
    has no stride.
    """
    stride = 1 if hertz else sound_wheel_point_stride(p)
    return np.array([stride if w.zone == 0.0 and w.ripple == 0.0 and w.depth == 0.0 else 1
                     for w in wheels], dtype=np.int64)


def crib_centres_m(p, cribs):
    """Return the x of each crib's centre (crib k: between sleepers k and k+1, 1-based) [m]."""
    return np.array([(k - 0.5) * p['sleeper_spacing_m'] for k in cribs], dtype=np.float64)


def wheel_profiles(p, count):
    """Tabulate each distinct wheel of ``p`` once; return (profiles, table of each wheel).

    Wheel k has the flat of axle_flat_lengths_mm[k] (empty: axle 1 that of
    flat_length_mm or rounded_flat_length_mm, the others none) with the shape
    parameters of ``p`` (and the polygon, on every wheel); equal wheels share
    one table.
    """
    given = p['axle_flat_lengths_mm']
    lengths = list(given) if given else [None] + [0.0] * (count - 1)
    distinct = list(dict.fromkeys(lengths))
    profiles = []
    for length in distinct:
        if length is None:                  # the flat of flat_length_mm as it is
            one = p
        elif length == 0.0:
            one = dict(p, flat_shape='chord', flat_length_mm=0.0)
        else:
            one = dict(p, flat_length_mm=length, rounded_flat_length_mm=length)
        profiles.append(wheel_profile(one))
    return profiles, np.array([distinct.index(v) for v in lengths], dtype=np.int64)
