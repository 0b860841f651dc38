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

"""The vehicle over the rail: the paper's quarter chain, or the four-axle wagon.

Both are linear systems of a few vertical unknowns (positive upwards) and
pitch rotations (positive lifting the leading end, +x), written here as
their own small matrices M, C, K and weights; track.assemble places them
after the track's unknowns.  Each wheel has a *contact mass* m_bg1 under
its wheel set m_bg2 (Appendix 2): the wheel-rail contact acts on it.

* ``quarter`` (Appendix 2, Eqs. A.2.1-A.2.4): m_bg1 - m_bg2 - m_bg3 - m_bg4
  in a chain of springs and dampers.
* ``wagon``: the vertical half wagon over one rail of Zhai's vehicle model:
  the car body (bounce z_c, pitch phi_c) on two bogie frames (z_b, phi_b)
  through the secondary suspension, each bogie on two wheel sets through
  the primary suspension, each wheel set on its contact mass.  Its parts
  are built from the paper's per-wheel values: the half car body is four
  eighths (4 m_bg4), the half bogie frame two quarters (2 m_bg3), one
  bogie side's secondary spring carries two wheels (2 k_bg34, 2 c_bg34),
  the primary spring of an axle is k_bg23, c_bg23.

Every spring joins two *points*, each a linear combination of unknowns (a
bogie frame's point over axle k moves by z_b + phi_b s_k); a spring of
stiffness k between points a and b adds k (a - b)(a - b)^T to K.

For each wheel, the *chain* is the quarter model's four points seen from
that wheel: its contact mass, its wheel set, the bogie frame over its axle
and the car body over its bogie.  The record gives these per wheel, so that
m_bg1..m_bg4 mean the same in both models.
"""

from typing import List, NamedTuple

import numpy as np

from ..schema import axle_offsets_m


class Vehicle(NamedTuple):
    """A vehicle's linear model in its own unknowns (numbered from 0)."""

    names: tuple              # name of each unknown
    mass: np.ndarray          # (n, n), diagonal
    damping: np.ndarray       # (n, n)
    stiffness: np.ndarray     # (n, n)
    load: np.ndarray          # (n,) weights (and the moment of an off-centre load), N
    contact_mass: np.ndarray  # (W,) the unknown of each wheel's contact mass m_bg1
    chain: np.ndarray         # (W, 4, n): m_bg1..m_bg4 of each wheel from the unknowns
    axle_offsets: np.ndarray  # (W,) distance of each axle behind axle 1, m
    weight: float             # total weight, N
    gravity: float            # g, m/s^2
    chain_springs: object     # for a chain of four (unknowns 0-3): its springs, else None


class _Builder:
    """Unknowns, masses and springs between points of a vehicle."""

    def __init__(self):
        self.names: List[str] = []
        self.masses: List[float] = []
        self.springs = []           # (point a, point b, k, c); b None: ground

    def unknown(self, name, mass):
        self.names.append(name)
        self.masses.append(mass)
        return len(self.names) - 1

    def point(self, *terms):
        """Return a point moving by sum(coef * unknown) over ``terms`` = (unknown, coef)..."""
        return tuple(terms)

    def spring(self, a, b, k, c):
        self.springs.append((a, b, k, c))

    def vectors(self, point):
        out = np.zeros(len(self.names))
        for index, coef in point:
            out[index] += coef
        return out

    def matrices(self):
        n = len(self.names)
        stiff, damp = np.zeros((n, n)), np.zeros((n, n))
        for a, b, k, c in self.springs:
            d = self.vectors(a) - self.vectors(b)
            stiff += k * np.outer(d, d)
            damp += c * np.outer(d, d)
        return np.diag(self.masses), damp, stiff


def per_wheel(p):
    """Return the paper's per-wheel values (SI): masses m_bg1..4, the chain's springs, dampers."""
    masses = np.array([p['contact_mass_kg'], p['wheelset_mass_kg'], p['bogie_mass_kg'],
                       p['car_body_mass_kg']])
    springs = np.array([p['wheelset_stiffness_mn_m'], p['bogie_stiffness_mn_m'],
                        p['car_body_stiffness_mn_m']]) * 1e6
    dampers = np.array([p['wheelset_damping_kns_m'] + p['contact_mass_damping_kns_m'],
                        p['bogie_damping_kns_m'], p['car_body_damping_kns_m']]) * 1e3
    return masses, springs, dampers


def quarter_vehicle(p) -> Vehicle:
    """Build the paper's chain m_bg1 - m_bg2 - m_bg3 - m_bg4 (Appendix 2)."""
    masses, springs, dampers = per_wheel(p)
    b = _Builder()
    q = [b.unknown(f'm_bg{i + 1}', masses[i]) for i in range(4)]
    for i in range(3):
        b.spring(b.point((q[i], 1.0)), b.point((q[i + 1], 1.0)), springs[i], dampers[i])
    chain = np.eye(4)[None, :, :]
    return _finish(b, p, np.array([q[0]]), chain, np.zeros(1), load_offset=0.0,
                   chain_springs=springs)


def wagon_vehicle(p, axle_offsets=None) -> Vehicle:
    """Build the half wagon over one rail: car body, bogies, the wheel sets in ``axle_offsets``.

    ``axle_offsets`` (m behind axle 1) defaults to the schema's four axles:
    two bogies of two axles.  A bogie or the car body over a single support
    has no pitch (it would have no stiffness): with one axle the wagon is
    the quarter chain, the reduction the tests check.
    """
    masses, springs, dampers = per_wheel(p)
    offsets = np.asarray(axle_offsets_m(p) if axle_offsets is None else axle_offsets,
                         dtype=float)
    n_axles = offsets.size
    per_bogie = 2 if n_axles >= 2 else 1
    n_bogies = max(n_axles // per_bogie, 1)
    b = _Builder()
    contact, wheelset = [], []
    for k in range(n_axles):
        contact.append(b.unknown(f'contact_mass_{k + 1}', masses[0]))
        wheelset.append(b.unknown(f'wheelset_{k + 1}', masses[1]))
    bogie_centres = np.array([offsets[i * per_bogie:(i + 1) * per_bogie].mean()
                              for i in range(n_bogies)])
    car_centre = bogie_centres.mean()
    bogies = []
    for i in range(n_bogies):
        z = b.unknown(f'bogie_{i + 1}', per_bogie * masses[2])
        phi = (b.unknown(f'bogie_{i + 1}_pitch', p['bogie_pitch_inertia_kgm2'])
               if per_bogie > 1 else None)
        bogies.append((z, phi))
    z_c = b.unknown('car_body', n_axles * masses[3])
    phi_c = (b.unknown('car_body_pitch', p['car_body_pitch_inertia_kgm2'])
             if n_bogies > 1 else None)

    def at(z, phi, ahead):
        """Return the point ``ahead`` m in front of a body's centre."""
        return b.point((z, 1.0)) if phi is None else b.point((z, 1.0), (phi, ahead))

    chain_points = []
    for k in range(n_axles):
        i = k // per_bogie
        z_b, phi_b = bogies[i]
        over_axle = at(z_b, phi_b, bogie_centres[i] - offsets[k])
        b.spring(b.point((contact[k], 1.0)), b.point((wheelset[k], 1.0)), springs[0],
                 dampers[0])
        b.spring(b.point((wheelset[k], 1.0)), over_axle, springs[1], dampers[1])
        chain_points.append((b.point((contact[k], 1.0)), b.point((wheelset[k], 1.0)),
                             over_axle, at(z_c, phi_c, car_centre - bogie_centres[i])))
    for i in range(n_bogies):
        z_b, _ = bogies[i]
        b.spring(at(z_c, phi_c, car_centre - bogie_centres[i]), b.point((z_b, 1.0)),
                 per_bogie * springs[2], per_bogie * dampers[2])
    chain = np.array([[b.vectors(point) for point in points] for points in chain_points])
    return _finish(b, p, np.array(contact), chain, offsets,
                   load_offset=p['car_body_load_offset_m'], car=(z_c, phi_c),
                   chain_springs=springs if n_axles == 1 else None)


def _finish(b, p, contact, chain, offsets, load_offset, car=None,
            chain_springs=None) -> Vehicle:
    """Matrices and weights; an off-centre car body load adds its moment on the pitch."""
    mass, damp, stiff = b.matrices()
    g = p['gravity_mps2']
    load = -g * np.diag(mass).copy()
    rotations = [i for i, name in enumerate(b.names) if name.endswith('pitch')]
    load[rotations] = 0.0
    if car is not None and car[1] is not None:
        load[car[1]] = -g * mass[car[0], car[0]] * load_offset
    weight = float(g * sum(mass[i, i] for i in range(len(b.names)) if i not in rotations))
    return Vehicle(tuple(b.names), mass, damp, stiff, load, contact.astype(np.int64),
                   chain, offsets, weight, g, chain_springs)


def vehicle_of(p) -> Vehicle:
    """Build the vehicle of ``p['vehicle_model']``."""
    return wagon_vehicle(p) if p['vehicle_model'] == 'wagon' else quarter_vehicle(p)


def static_state(vehicle: Vehicle, contact_displacements):
    """Rest state of the vehicle on its contact masses; the contact forces they need.

    The contact masses are held at ``contact_displacements``; the other
    unknowns follow from K_ff u_f = F_f - K_fc q (the vehicle without its
    contact masses is held by springs only, so K_ff is regular).  Returns
    (u, contact forces, compression positive): each wheel's share of the
    weight by the vehicle's statics.  The wagon is statically determinate
    (a rigid body on two springs, twice over), so these shares are the
    lever rule's, whatever the rail's deflection.
    """
    if vehicle.chain_springs is not None:
        return _chain_state(vehicle, contact_displacements)
    n = vehicle.mass.shape[0]
    c = vehicle.contact_mass
    free = np.setdiff1d(np.arange(n), c)
    k = vehicle.stiffness
    u = np.zeros(n)
    u[c] = contact_displacements
    u[free] = np.linalg.solve(k[np.ix_(free, free)],
                              vehicle.load[free] - k[np.ix_(free, c)] @ u[c])
    forces = k[c] @ u - vehicle.load[c]
    return u, forces


def _chain_state(vehicle: Vehicle, contact_displacements):
    """``static_state`` of a chain of four, spring by spring from m_bg1 up.

    Each spring carries the weight of the masses above it:
    q_bg(i+1) = q_bg(i) - g sum(m_bg(i+1..4)) / k_bg(i,i+1).  (The
    arithmetic of the quarter model before the wagon, kept so that its runs
    stay the same to the last bit: an impact magnifies a rounding 1e10-fold.)
    """
    m = np.diag(vehicle.mass)
    offsets = np.zeros(4)
    for i in range(3):
        offsets[i + 1] = (offsets[i]
                          - vehicle.gravity * m[i + 1:].sum() / vehicle.chain_springs[i])
    q = np.asarray(contact_displacements, dtype=float).reshape(-1)[0]
    return q + offsets, np.array([vehicle.weight])
