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

"""A whole train over the site: its wagons take *slots* of the model as they come.

The model holds a fixed number of wagon slots (schema.wagon_slots: the most
wagons that can be near the section at once), each the four-axle wagon of
model.vehicle, so the cost of a step does not depend on the train's length.
A wagon takes a free slot when its first axle reaches the entry ramp (every
wheel of it then on the static support, model.section, so it starts in its
exact static state) and frees it when its last axle has left the exit ramp.
Between kernel calls (at those events only) a slot's wheels are given the
wagon's places in the train, flats, angles and support heights, and its
unknowns the wagon's masses (its block of A^-1 too: A is block-diagonal in
the vehicle) and static state.  A free slot is parked: no load, at rest,
its wheels far from the rail.

:class:`TrainSimulation` builds the model once for a vehicle type;
``start_passage(consist, speed_kmh, angles)`` returns a
:class:`TrainPassage` whose ``advance(n)`` works as ``Passage.advance``
and also returns, per record row, the train wheel in each slot.
"""

import bisect
import math
from typing import Any, Dict, List, NamedTuple, Optional, Sequence, Tuple

import numpy as np
import scipy.sparse.linalg as spla

from .fpenv import kept_fp_control
from .integrator import BETA, GAMMA, make_integrator
from .record import n_columns, Record, record_sizes
from .simulation import PassageClock, SolverError
from .step import advance, make_work, new_state, STATUS_OK
from ..compat import check_versions
from ..model import irregularity
from ..model.compiled import compile_model, point_strides, to_scipy
from ..model.contact import nonlinear_forces
from ..model.rail_surface import faded_surface
from ..model.section import influence_line, InfluenceLine, support_heights
from ..model.vehicle import static_state, Vehicle, wagon_vehicle
from ..model.wheel import dip_table, wheel_profile
from ..model.window import full_window
from ..schema import resolve, section_ramps_m, wagon_slots
from ..schema.consist import Consist, VehicleType

#: Wheels farther apart than this are not coupled through the rail's A^-1 [m]
#: (docs/MODEL.md: its entries are below 1e-16 of the diagonal's at 6.8 m).
PAIR_REACH_M = 7.5
#: How far the influence line of the static support reaches [m].
INFLUENCE_REACH_M = 9.0
#: A parked slot's wheels: this far ahead of the train's front [m], their
#: support this far below the rail [m] (never touched).
PARKED_AHEAD_M = 1.0e3
PARKED_SUPPORT_M = -1.0
#: A flat that is in the contact window when its wheel has fully entered the
#: section (or reaches the exit ramp) is set (or taken off) this much later
#: [m of travel] (see ``TrainPassage``).
FLAT_RETRY_M = 0.1
#: The flat is clear of the window when it changes no gap by more than its
#: table's ripple (model.wheel) and this [m].
FLAT_CLEAR_M = 1e-9
AXLES = 4
#: The kinds of the passage's events, in the order they apply at one place.
FREE, TAKE, FLAT_ON, FLAT_OFF = 0, 1, 2, 3


class Slot(NamedTuple):
    """The unknowns of one wagon slot."""

    first: int                  # its first unknown (global)
    size: int                   # its unknowns
    wheels: Tuple[int, ...]     # its wheels (model wheel indices)


class TrainWheels(NamedTuple):
    """Per wheel of a train, front to back."""

    offsets: np.ndarray         # behind the train's first axle [m]
    loads: np.ndarray           # static wheel loads (lever rule) [N]
    heights: np.ndarray         # the static support's height c_j [m]
    tables: np.ndarray          # the profile table of each wheel
    angles: np.ndarray          # flat angle as the wheel's centre passes x = 0 [rad]


def wagon_params(p: Dict[str, Any], vtype: VehicleType, car_body_mass_kg: float):
    """Return ``p`` with a wagon's geometry and car body (the pitch inertia scaled by its mass)."""
    scale = car_body_mass_kg / p['car_body_mass_kg']
    return dict(p, car_body_mass_kg=car_body_mass_kg,
                car_body_pitch_inertia_kgm2=p['car_body_pitch_inertia_kgm2'] * scale,
                bogie_centre_distance_m=vtype.bogie_centre_distance_m,
                bogie_wheelbase_m=vtype.bogie_wheelbase_m)


def wagon_of(p, vtype: VehicleType, car_body_mass_kg: float) -> Vehicle:
    """Build one wagon of ``vtype`` (model.vehicle.wagon_vehicle), axle 1 at 0."""
    offsets = np.array(vtype.axle_offsets_m) - vtype.axle_offsets_m[0]
    return wagon_vehicle(wagon_params(p, vtype, car_body_mass_kg), offsets)


def stacked(vehicles: Sequence[Vehicle]) -> Vehicle:
    """Return the vehicles side by side as one Vehicle (block-diagonal matrices)."""
    sizes = [v.mass.shape[0] for v in vehicles]
    n = sum(sizes)
    firsts = np.cumsum([0] + sizes[:-1])
    mass, damp, stiff = (np.zeros((n, n)) for _ in range(3))
    chain = np.zeros((sum(v.contact_mass.size for v in vehicles), 4, n))
    names, contact, load, offsets = [], [], [], []
    w = 0
    for first, v, size in zip(firsts, vehicles, sizes):
        block = slice(first, first + size)
        mass[block, block], damp[block, block], stiff[block, block] = \
            v.mass, v.damping, v.stiffness
        names += [f'slot_{len(offsets)}_{name}' for name in v.names]
        contact.append(v.contact_mass + first)
        load.append(v.load)
        for k in range(v.contact_mass.size):
            chain[w, :, block] = v.chain[k]
            w += 1
        offsets.append(v.axle_offsets)
    return Vehicle(tuple(names), mass, damp, stiff, np.concatenate(load),
                   np.concatenate(contact), chain, np.concatenate(offsets),
                   float(sum(v.weight for v in vehicles)), vehicles[0].gravity, None)


def rail_pairs(vtype: VehicleType, n_slots: int, element_length: float):
    """Return (pair of each two wheels, all -1; the signed shift of each band).

    A band for every distance within PAIR_REACH_M between two axles of a
    train of ``vtype`` wagons, either way round.
    """
    positions = np.array([k * vtype.length_over_couplers_m + x
                          for k in range(n_slots + 2) for x in vtype.axle_offsets_m])
    d = np.abs(positions[:, None] - positions[None, :])
    near = d[(d > 0.0) & (d <= PAIR_REACH_M)]
    shifts = sorted({2 * int(round(x / element_length)) for x in near})
    signed = np.array([-s for s in reversed(shifts)] + shifts, dtype=np.int64)
    n_w = AXLES * n_slots
    return np.full((n_w, n_w), -1, dtype=np.int64), signed


class TrainSimulation:
    """The section, its integrator and wagon slots for trains of one vehicle type.

    ``longest_flat_mm``: the longest flat of the trains it will run (the
    contact window is sized for it: schema.contact_window_half_width_m).
    """

    def __init__(self, params: Dict[str, Any], vtype: VehicleType, longest_flat_mm: float = 0.0,
                 rail_profile=None):
        check_versions()
        given = dict(params)
        if given.get('vehicle_model') != 'train':   # the wagon's data, without a train file
            given['vehicle_model'] = 'wagon'
        p = resolve(given)
        self.params = p
        self.vtype = vtype
        if rail_profile is None:
            rail_profile = irregularity.read_rail_profile(p)
        self.ramp = np.array(section_ramps_m(p))
        self.n_slots = wagon_slots(p, vtype.length_over_couplers_m,
                                   vtype.axle_offsets_m[-1] - vtype.axle_offsets_m[0])
        loaded = wagon_of(p, vtype, p['car_body_mass_kg'])
        n_w = AXLES * self.n_slots
        self.longest_flat_mm = float(longest_flat_mm)
        flat = dict(p, axle_flat_lengths_mm=[self.longest_flat_mm] + [0.0] * (n_w - 1))
        model = compile_model(flat, rail_profile, stacked([loaded] * self.n_slots))
        model = model._replace(surface=faded_surface(model.surface, self.ramp))
        size = loaded.mass.shape[0]
        self.slots = tuple(Slot(model.first_vehicle + k * size, size,
                                tuple(range(AXLES * k, AXLES * (k + 1))))
                           for k in range(self.n_slots))
        pairs = rail_pairs(vtype, self.n_slots, model.element_length)
        self.model = model._replace(support_on=1, support_ramp=self.ramp)
        self.integrator = make_integrator(self.model, p['time_step_s'],
                                          p['newton_tolerance_m'], p['newton_max_iterations'],
                                          pairs)
        self.work = make_work(self.model, self.integrator)
        self.line: InfluenceLine = influence_line(self.model, INFLUENCE_REACH_M)
        self._settled = self._track_at_rest(self.model.first_vehicle)
        self._wagons: Dict[float, Tuple[Vehicle, np.ndarray]] = {}
        self._profiles: Dict[Tuple[float, str], Any] = {}
        self._passages = 0

    def _track_at_rest(self, nt):
        """Return the track's static state under its own weight (no wheel on it)."""
        u = np.zeros(self.model.n_dofs)
        u[:nt] = spla.spsolve(to_scipy(self.model.stiffness)[:nt, :nt].tocsc(),
                              self.model.load[:nt])
        return u

    def wagon(self, car_body_mass_kg: float) -> Tuple[Vehicle, np.ndarray]:
        """Return a wagon of this mass and the inverse of its block of A (cached)."""
        if car_body_mass_kg not in self._wagons:
            v = wagon_of(self.params, self.vtype, car_body_mass_kg)
            a = newmark_matrix_of(v, self.integrator.dt)
            self._wagons[car_body_mass_kg] = (v, np.linalg.inv(a))
        return self._wagons[car_body_mass_kg]

    def profile(self, length_mm: float, shape: str):
        """Return the wheel profile of a flat (model.wheel.wheel_profile), cached."""
        key = (float(length_mm), shape)
        if key not in self._profiles:
            p = self.params
            one = (dict(p, flat_shape='chord', flat_length_mm=0.0) if length_mm == 0.0 else
                   dict(p, flat_shape=shape, flat_length_mm=length_mm,
                        rounded_flat_length_mm=length_mm))
            self._profiles[key] = wheel_profile(one)
        return self._profiles[key]

    def start_passage(self, consist: Consist, speed_kmh: float,
                      flat_angles_rad: Optional[Sequence[float]] = None) -> 'TrainPassage':
        """Start ``consist`` at ``speed_kmh``, its first axle at the entry ramp.

        ``flat_angles_rad``: each wheel's flat angle as its centre passes
        x = 0, front to back (None: the consist's, else the set's).
        """
        if any(consist.type_of(v) != self.vtype for v in consist.vehicles):
            raise ValueError('every vehicle of the train must be of the simulation type')
        longest = max(max(v.axle_flat_lengths_mm) for v in consist.vehicles)
        if longest > self.longest_flat_mm:
            raise ValueError(f'the train has a flat of {longest:g} mm, longer than the '
                             f'{self.longest_flat_mm:g} mm its simulation was built for')
        passage = TrainPassage(self, self._passages, consist, speed_kmh, flat_angles_rad)
        self._passages += 1
        return passage


def newmark_matrix_of(vehicle: Vehicle, dt: float) -> np.ndarray:
    """Return the vehicle's block of A (Eq. 71), dense."""
    return (vehicle.stiffness + GAMMA / (BETA * dt) * vehicle.damping
            + vehicle.mass / (BETA * dt * dt))


class TrainPassage(PassageClock):
    """One train's passage over the section: the slots' state and the events.

    A flatted wheel rolls as a round one until it has wholly entered the
    section (the end of the entry ramp) and gets its flat there, at the
    first moment the flat is clear of the contact window; it loses the flat
    again as it reaches the exit ramp, likewise.  On the rigid support its
    impacts would be about twice as hard as on the track and would set the
    wagon's body bouncing, before the site and, with its other bogie still
    on the site, while it is measured.
    """

    def __init__(self, sim: TrainSimulation, index: int, consist: Consist, speed_kmh: float,
                 flat_angles_rad):
        self.sim = sim
        self.index = index
        self.consist = consist
        p = sim.params
        speed = speed_kmh / 3.6
        wheels = self._wheels(consist, flat_angles_rad)
        self.wheels = wheels
        profiles = [sim.profile(*key) for key in self._wheel_keys]
        radius = p['wheel_radius_m']
        base = sim.model
        self.model = base._replace(
            speed=speed, spin=speed / radius,
            tables=np.stack([w.table for w in profiles]),
            dips=np.stack([dip_table(w.table, radius) for w in profiles]))
        self._zone = np.array([w.zone for w in profiles])
        self._ripple = np.array([w.ripple for w in profiles])
        self._depth = np.array([w.depth for w in profiles])
        self._stride = point_strides(p, profiles, p['contact_model'] == 'hertz')
        ramp = sim.ramp
        vehicle_axles = [(AXLES * i, AXLES * i + AXLES - 1) for i in range(len(consist.vehicles))]
        # (x of the train's front, kind, vehicle or wheel), in order
        self.events: List[Tuple[float, int, int]] = []
        for i, (first, last) in enumerate(vehicle_axles):
            self.events.append((ramp[0] + wheels.offsets[first], TAKE, i))
            self.events.append((ramp[3] + wheels.offsets[last], FREE, i))
        for j in np.flatnonzero(wheels.tables != 0):
            self.events.append((ramp[1] + wheels.offsets[j], FLAT_ON, int(j)))
            self.events.append((ramp[2] + wheels.offsets[j], FLAT_OFF, int(j)))
        self.events.sort()
        self.x_start = float(ramp[0])
        self.x_end = float(ramp[3] + wheels.offsets[-1])
        m = self.model
        self.state = new_state(m, sim._settled, self.x_start, np.zeros(m.n_wheels))
        self.slot_vehicle = np.full(sim.n_slots, -1, dtype=np.int64)
        self.slot_wheel = np.full(m.n_wheels, -1, dtype=np.int64)
        for k in range(sim.n_slots):
            self._park(k)
        self._next_event = 0
        self._apply_events(self.x_start)
        self._chunk = None

    # -- the train's wheels ---------------------------------------------------

    def _wheels(self, consist: Consist, angles) -> TrainWheels:
        p = self.sim.params
        positions = np.array(consist.axle_positions_m)
        offsets = positions - positions[0]
        loads = np.concatenate([
            static_state(self.sim.wagon(v.car_body_mass_kg)[0], np.zeros(AXLES))[1]
            for v in consist.vehicles])
        heights = support_heights(self.sim.line, -offsets, loads)
        keys = []
        for v in consist.vehicles:
            shapes = v.flat_shapes or (p['flat_shape'],) * AXLES
            for a in range(AXLES):
                keys.append((float(v.axle_flat_lengths_mm[a]), shapes[a]))
        distinct = list(dict.fromkeys([(0.0, p['flat_shape'])] + keys))
        self._wheel_keys = distinct
        tables = np.array([distinct.index(k) for k in keys], dtype=np.int64)
        if angles is None:
            given = np.radians(p['axle_flat_angles_deg'] or [p['flat_angle_deg']] * AXLES)
            angles = np.concatenate([
                np.radians(v.axle_flat_angles_deg) if v.axle_flat_angles_deg is not None
                else np.resize(given, AXLES) for v in consist.vehicles])
        angles = np.asarray(angles, dtype=float)
        if angles.shape != offsets.shape:
            raise ValueError(f'{offsets.size} flat angles needed, one per wheel of the train')
        return TrainWheels(offsets, loads, heights, tables, angles)

    def wheel_flats(self) -> List[Tuple[float, str, float]]:
        """Return each train wheel's flat, front to back: (length mm, shape, depth m)."""
        return [(length, shape, float(self._depth[table]))
                for (length, shape), table in ((self._wheel_keys[t], t)
                                               for t in self.wheels.tables)]

    # -- slots ----------------------------------------------------------------

    def _park(self, k: int) -> None:
        """Free slot k: no load, at rest, its wheels far ahead off the rail."""
        sim, m, st = self.sim, self.model, self.state
        slot = sim.slots[k]
        dofs = slice(slot.first, slot.first + slot.size)
        m.load[dofs] = 0.0
        st.u[dofs] = st.v[dofs] = st.a[dofs] = 0.0
        st.f_nl[dofs] = 0.0
        for w in slot.wheels:
            m.axle_offsets[w] = -PARKED_AHEAD_M - w
            m.support_height[w] = PARKED_SUPPORT_M
            m.support_load[w] = 0.0
            self._set_wheel_table(w, 0)
            st.beta_start[w] = 0.0
            self.slot_wheel[w] = -1
        self.slot_vehicle[k] = -1
        self._set_pairs()

    def _take(self, k: int, i: int) -> None:
        """Give slot k to vehicle i: its places, flats, masses and static state."""
        sim, m, st, tw = self.sim, self.model, self.state, self.wheels
        slot = sim.slots[k]
        vehicle = self.consist.vehicles[i]
        wagon, inv = sim.wagon(vehicle.car_body_mass_kg)
        dofs = slice(slot.first, slot.first + slot.size)
        local = slice(slot.first - m.first_vehicle, slot.first - m.first_vehicle + slot.size)
        m.point_mass[dofs] = np.diag(wagon.mass)
        m.load[dofs] = wagon.load
        sim.integrator.inv_vehicle[local, local] = inv
        x_front = float(st.clock[1] + m.speed * st.clock[0])
        radius = m.nominal_radius
        q1 = np.zeros(AXLES)
        for a, w in enumerate(slot.wheels):
            j = AXLES * i + a
            m.axle_offsets[w] = tw.offsets[j]
            m.support_height[w] = tw.heights[j]
            m.support_load[w] = tw.loads[j]
            self._set_wheel_table(w, 0)         # round until FLAT_ON
            st.beta_start[w] = tw.angles[j] - (st.clock[1] - tw.offsets[j]) / radius
            self.slot_wheel[w] = j
            beta_now = st.beta_start[w] - m.spin * st.clock[0]
            q1[a] = self._resting_contact(w, x_front - tw.offsets[j], beta_now, tw.loads[j],
                                          tw.heights[j])
        u_wagon, forces = static_state(wagon, q1)
        st.u[dofs] = u_wagon
        st.v[dofs] = st.a[dofs] = 0.0
        st.f_nl[dofs] = 0.0
        st.f_nl[slot.first + wagon.contact_mass] = forces
        self.slot_vehicle[k] = i
        self._set_pairs()

    def _switch_flat(self, j: int, x_front: float, kind: int) -> None:
        """Give wheel j its flat (FLAT_ON) or take it off (FLAT_OFF) if clear of the window.

        The flat is clear when the switch moves no gap of the window's
        points beyond the flat table's ripple; else the event comes again
        :data:`FLAT_RETRY_M` later.  A flat not yet set when its wheel
        reaches the exit ramp is never set.
        """
        m, st = self.model, self.state
        w = int(np.flatnonzero(self.slot_wheel == j)[0])
        flat = int(self.wheels.tables[j])
        if kind == FLAT_ON and x_front - self.wheels.offsets[j] >= self.sim.ramp[2]:
            return
        before, after = (0, flat) if kind == FLAT_ON else (flat, 0)
        if int(m.wheel_table[w]) != before:
            return
        x = x_front - m.axle_offsets[w]
        beta = st.beta_start[w] - m.spin * st.clock[0]
        self._set_wheel_table(w, 0)
        geo, n_cand = full_window(m, x, beta, 0.0, w)
        points = geo.candidates[:n_cand].copy()        # a round wheel's: every stride-th
        round_gap = geo.gap[points]
        self._set_wheel_table(w, flat)
        flat_gap = full_window(m, x, beta, 0.0, w)[0].gap[points]
        self._set_wheel_table(w, after)
        if np.max(np.abs(flat_gap - round_gap)) > self._ripple[flat] + FLAT_CLEAR_M:
            self._set_wheel_table(w, before)
            bisect.insort(self.events, (x_front + FLAT_RETRY_M, kind, j),
                          lo=self._next_event + 1)

    def _set_wheel_table(self, w: int, table: int) -> None:
        m = self.model
        m.wheel_table[w] = table
        m.flat_zone[w] = self._zone[table]
        m.ripple[w] = self._ripple[table]
        m.flat_depth[w] = self._depth[table]
        m.point_stride[w] = self._stride[table]

    def _set_pairs(self) -> None:
        """Point each two held wheels at the band of their distance (-1: too far or parked).

        Also each held wheel's influence on the others' support (solver.support).
        """
        integ, m = self.sim.integrator, self.model
        pair_of, shifts = integ.pair_of, integ.cross_shift
        held = np.flatnonzero(self.slot_wheel >= 0)
        pair_of[:] = -1
        m.support_influence[:] = 0.0
        offsets = m.axle_offsets[held]
        m.support_influence[np.ix_(held, held)] = self.sim.line.at(
            offsets[:, None] - offsets[None, :])
        le = m.element_length
        for w in held:
            for v in held:
                if v <= w:
                    continue
                d = m.axle_offsets[v] - m.axle_offsets[w]
                if abs(d) > PAIR_REACH_M:
                    continue
                found = np.flatnonzero(shifts == 2 * int(round(d / le)))
                pair_of[w, v] = pair_of[v, w] = found[0]

    def _resting_contact(self, w: int, x: float, beta: float, load: float,
                         height: float) -> float:
        """Return m_bg1's height at rest on the support under ``load`` (the contact law)."""
        m = self.model
        geo, n_cand = full_window(m, x, beta, 0.0, w)
        le = m.element_length
        e = min(max(int((x - m.window_half) / le), 0), m.n_elements - 1)
        e_hi = min(max(int((x + m.window_half) / le), 0), m.n_elements - 1)
        nr = 2 * (e_hi + 2 - e)
        size = nr + 1
        u = np.zeros(size)
        u[0:nr:2] = height
        force = np.zeros(size)
        jac = np.zeros((size, size))
        empty = np.zeros(0, dtype=np.int64)
        hertz = (load / (4.0 / 3.0 * m.e_ekv * math.sqrt(m.nominal_radius))) ** (2.0 / 3.0)
        q = height - hertz - float(np.min(geo.gap[:n_cand])) if n_cand else height - hertz
        for _ in range(100):
            u[nr] = q
            total, _, _ = nonlinear_forces(m, geo, n_cand, u, np.zeros(size), e, nr, nr, x,
                                           empty, empty, (0.0, 0.0, 0.0), force, jac)
            if abs(total - load) <= 1e-10 * load:
                break
            slope = jac[nr, nr]         # d force / d q1 < 0 in contact
            q -= (total - load) / slope if slope < 0.0 else 1e-6
        else:
            raise SolverError(f'no resting contact found for wheel {w} at x = {x:g} m')
        return q

    # -- events and steps -----------------------------------------------------

    def _apply_events(self, x_front: float) -> None:
        """Apply every event at or before ``x_front`` (frees before takes)."""
        while self._next_event < len(self.events) and \
                self.events[self._next_event][0] <= x_front + 1e-12:
            _, kind, i = self.events[self._next_event]
            if kind == TAKE:
                free = np.flatnonzero(self.slot_vehicle < 0)
                if free.size == 0:
                    raise SolverError(f'no free wagon slot for vehicle {i}')
                self._take(int(free[0]), i)
            elif kind == FREE:
                self._park(int(np.flatnonzero(self.slot_vehicle == i)[0]))
            else:
                self._switch_flat(i, x_front, kind)
            self._next_event += 1

    def passage_steps(self) -> int:
        """Return the number of time steps of the whole passage."""
        span = self.x_end - self.x_start
        return int(math.floor(span / (self.model.speed * self.sim.integrator.dt) + 1e-9))

    def advance(self, n_steps: int, record_every: int = 1, record_phase: int = 0,
                friction_every: int = 1) -> Tuple[Record, np.ndarray]:
        """Run up to ``n_steps`` steps; return their Record and the train wheel of each slot.

        The second array is (rows, wheels of the model): the train's wheel
        (0 the first axle) in each slot at each recorded row, -1 for a
        parked slot.  Raises SolverError on a failed step.
        """
        m, sim = self.model, self.sim
        sizes = record_sizes(m)
        if self._chunk is None or self._chunk.shape[0] < n_steps:
            self._chunk = np.empty((n_steps, n_columns(**sizes)))
        phase = record_phase % math.lcm(record_every, friction_every)
        dt = sim.integrator.dt
        rows_total = 0
        maps = []
        left = n_steps
        while left > 0 and not self.done:
            self._apply_events(self.position_m + m.speed * dt - 1e-12)
            x_stop = self.x_end
            if self._next_event < len(self.events):
                x_stop = min(x_stop, self.events[self._next_event][0])
            before = self.steps
            with kept_fp_control():
                _, rows = advance(m, sim.integrator, self.state, sim.work, left, x_stop,
                                  record_every, phase, friction_every,
                                  self._chunk[rows_total:])
            status = int(self.state.status[0])
            if status != STATUS_OK:
                raise SolverError(self._failure(status))
            maps.append(np.broadcast_to(self.slot_wheel.copy(), (rows, m.n_wheels)))
            rows_total += rows
            left -= self.steps - before
            if self.steps == before and self._next_event >= len(self.events):
                break
        record = Record.from_rows(self._chunk[:rows_total].copy(), **sizes)
        slot_map = (np.concatenate(maps) if maps else
                    np.zeros((0, m.n_wheels), dtype=np.int64)).copy()
        return record, slot_map

    def run(self, chunk_steps: int = 4000, record_every: int = 1):
        """Run the whole passage; return (Record, slot map) of every recorded step."""
        records, maps = [], []
        while not self.done:
            rec, slot_map = self.advance(chunk_steps, record_every)
            if rec.n_samples == 0 and self.done:
                break
            records.append(rec)
            maps.append(slot_map)
        return Record.concatenate(records), np.concatenate(maps)
