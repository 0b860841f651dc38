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

"""Whole trains over the site (solver.train): the section, the support, the slots.

The references are independent of the train's machinery: the wagon of
``vehicle_model: wagon`` on its own track from its own static start, and
a static solve of a long track under point loads worked out by hand.
"""

import math

import numpy as np
import pytest
import scipy.sparse.linalg as spla

from wheelflat_ros.model.rail import shape
from wheelflat_ros.model.track import assemble
from wheelflat_ros.model.vehicle import quarter_vehicle
from wheelflat_ros.schema import defaults, resolve
from wheelflat_ros.schema.consist import read_consist, WAGON_TARE_MASS_KG
from wheelflat_ros.solver.simulation import Simulation
from wheelflat_ros.solver.train import TrainSimulation

SITE = slice(26, 36)                    # sleepers 27..36, the instrumented ones
WAGON_AXLES = np.array([0.0, 1.85, 8.65, 10.5])   # behind axle 1 (the wagon's defaults)


def wagon_params(**changes):
    return resolve(dict(defaults('wagon'), **changes))


def consist_file(tmp_path, name, lines):
    path = tmp_path / f'{name}.yaml'
    path.write_text('vehicles:\n' + ''.join(f'  - {line}\n' for line in lines))
    return read_consist(str(path), wagon_params())


def train_run(p, consist, angles=None, longest_flat_mm=0.0):
    sim = TrainSimulation(p, consist.types[0], longest_flat_mm)
    return sim, sim.start_passage(consist, p['speed_kmh'], angles).run()


def angles_of(p, x_start):
    """Return the train's flat angles (at x = 0) that put its flats where the wagon's are."""
    return (math.radians(p['flat_angle_deg'])
            + (x_start - WAGON_AXLES) / p['wheel_radius_m'])


def aligned(p, wagon_rows, train_rows):
    """Cut the train's rows to the wagon run's: its front axle starts at the entry ramp."""
    v_dt = p['speed_kmh'] / 3.6 * p['time_step_s']
    lag = int(round((p['start_position_m'] - p['section_inset_m']) / v_dt))
    return train_rows[lag - 1:lag - 1 + wagon_rows.shape[0]]


@pytest.mark.parametrize('flats', [[0.0, 0.0, 0.0, 0.0], [0.0, 80.0, 0.0, 0.0]],
                         ids=['sound', 'flat-80mm-axle-2'])
def test_a_one_wagon_train_reads_at_the_site_as_the_wagon(tmp_path, flats):
    """Peak pad forces at the site and each wheel's peak contact force within 3 %.

    The wagon starts in static equilibrium with all four wheels on its
    64-sleeper track; the train's wagon enters the section over the ramps.
    3 % is the issue's bound: with the static support's heights from the
    influence line the two agree to 0.1 % (docs/MODEL.md), the rest of the
    bound covers the entry's residual transient and the couplings beyond
    solver.train.PAIR_REACH_M that the train drops.
    """
    p = wagon_params(axle_flat_lengths_mm=flats)
    wagon = Simulation(p).run().record
    line = '{type: wagon, axle_flat_lengths_mm: [%s]}' % ', '.join(map(str, flats))
    consist = consist_file(tmp_path, 'one', [line])
    _, (train, slots) = train_run(p, consist, angles_of(p, p['start_position_m']),
                                  max(flats))
    assert (slots[:, :4] == np.arange(4)).all()         # the wagon holds slot 0 throughout
    pads = aligned(p, wagon.pad_force, train.pad_force)[:, SITE]
    np.testing.assert_allclose(pads.max(axis=0), wagon.pad_force[:, SITE].max(axis=0),
                               rtol=0.03)
    for axle in range(1, 5):
        ours = aligned(p, wagon.pad_force, train.axle(axle).contact_force)
        np.testing.assert_allclose(ours.max(), wagon.axle(axle).contact_force.max(),
                                   rtol=0.03)


@pytest.mark.parametrize('rail, bound', [
    ({'weld_dip_depth_mm': 1.0}, 0.01),
    ({'rail_psd': 'fra5', 'rail_psd_seed': 3}, 0.08),
], ids=['weld-dip', 'fra5'])
def test_a_one_wagon_train_on_an_uneven_rail_reads_at_the_site_as_the_wagon(
        tmp_path, rail, bound):
    """The unevenness faded in over the entry ramp: the site's pad-force peaks as the wagon's.

    A 1 mm dipped weld at the site: within 1 % (both wagons arrive at it
    from a smooth rail; measured 0.03 %).  A class-5 rail from the spectrum
    of the FRA: within 8 % (measured 6.3 %), for the train's wagon has
    rolled 10 m over the uneven rail before the site, with the body motion
    that builds up, while the wagon model starts at rest in its static
    state 3 m before it (docs/MODEL.md).
    """
    p = wagon_params(axle_flat_lengths_mm=[0.0] * 4, **rail)
    wagon = Simulation(p).run().record
    consist = consist_file(tmp_path, 'one', ['{type: wagon, axle_flat_lengths_mm: [0, 0, 0, 0]}'])
    _, (train, slots) = train_run(p, consist, angles_of(p, p['start_position_m']))
    pads = aligned(p, wagon.pad_force, train.pad_force)[:, SITE]
    np.testing.assert_allclose(pads.max(axis=0), wagon.pad_force[:, SITE].max(axis=0),
                               rtol=bound)


def test_the_unevenness_fades_in_and_out_over_the_ramps():
    """Under a train the rail's unevenness is w(x) Delta Z: 0 off the section, as is on it.

    The fade's derivatives against central differences (step 1e-4 m: their
    error, h^2/6 times the next derivative, is far below the 1e-3 relative
    bound), and the table's slopes against its values' differences, as
    closely as the whole rail's.
    """
    from wheelflat_ros.model.rail_surface import faded_surface, rail_surface, section_fade
    from wheelflat_ros.schema import section_ramps_m
    p = wagon_params(rail_psd='german_low', rail_psd_seed=2)
    ramp = section_ramps_m(p)
    whole = rail_surface(p)
    faded = faded_surface(whole, ramp)
    x = whole.x0 + whole.step * np.arange(whole.dz.shape[0])
    inside = (x >= ramp[1]) & (x <= ramp[2])
    outside = (x <= ramp[0]) | (x >= ramp[3])
    np.testing.assert_array_equal(faded.dz[inside], whole.dz[inside])
    assert not np.any(faded.dz[outside]) and not np.any(faded.slope[outside])
    on_ramp = (x > ramp[0]) & (x < ramp[1])
    assert np.all(np.abs(faded.dz[on_ramp]) <= np.abs(whole.dz[on_ramp]))
    h = 1e-4
    xs = np.linspace(ramp[0] + 0.01, ramp[1] - 0.01, 50)
    _, w1, w2 = section_fade(ramp, xs)
    np.testing.assert_allclose((section_fade(ramp, xs + h)[0] - section_fade(ramp, xs - h)[0])
                               / (2 * h), w1, rtol=1e-3, atol=1e-9)
    np.testing.assert_allclose((section_fade(ramp, xs + h)[1] - section_fade(ramp, xs - h)[1])
                               / (2 * h), w2, rtol=1e-3, atol=1e-6)
    # the table's slopes are its values' derivative as closely as the whole rail's are
    # central differences, away from the table's ends and from the ramps' ends (where
    # w'' jumps and a difference across the jump errs by about h |dz| |jump| / 4)
    away = np.min(np.abs(x[:, None] - np.asarray(ramp)[None, :]), axis=1) > 2.5 * whole.step
    away[[0, -1]] = False

    def error(surface):
        return np.abs(surface.slope - np.gradient(surface.dz, surface.step))[away].max()
    assert error(faded) <= 2.0 * error(whole)
    assert faded.on == 1


def static_pad_forces(p, wheel_x, loads, n_sleepers=200):
    """Pad forces of a long track's sleepers under point loads: K_T u = F, solved directly."""
    long = dict(p, n_sleepers=n_sleepers)
    asm = assemble(long, quarter_vehicle(long))
    lay = asm.layout
    nt = lay.first_vehicle_dof
    force = np.zeros(nt)
    for x, load in zip(wheel_x, loads):
        e = int(x / lay.element_length)
        n, _, _ = shape(x / lay.element_length - e, lay.element_length)
        force[2 * e:2 * e + 4] -= load * n
    u = spla.spsolve(asm.stiffness.tocsc()[:nt, :nt], force)
    rail = np.array([u[lay.rail_w(lay.sleeper_node(j))] for j in range(n_sleepers)])
    sleeper = np.array([u[lay.sleeper(j)] for j in range(n_sleepers)])
    return p['pad_stiffness_mn_m'] * 1e6 * (sleeper - rail)


def test_a_slow_sound_train_loads_the_site_as_the_static_superposition(tmp_path):
    """At 20 km/h the pad forces at the site are the static ones of all wheels, within 2 %.

    A loaded and an empty wagon: the wheel loads are worked out by hand,
    g (m_bg1 + m_bg2 + m_bg3 + m_bg4) with an empty wagon's m_bg4 its tare's
    eighth less the running gear; the reference is a 200-sleeper track
    solved statically.  Compared when the two neighbouring bogies (axle 4
    of the first wagon, axle 1 of the second) straddle sleeper 31 and when
    the first wagon's rear bogie stands centred on it, each sleeper of the
    site within 2 % of the largest static pad force (the issue's bound; the
    inertia of the track at 20 km/h and the sleepers' passing are far below
    it).
    """
    p = wagon_params(speed_kmh=20.0)
    sound = 'axle_flat_lengths_mm: [0, 0, 0, 0]'
    consist = consist_file(tmp_path, 'two', ['{type: wagon, load: loaded, %s}' % sound,
                                             '{type: wagon, load: empty, %s}' % sound])
    _, (train, slots) = train_run(p, consist)
    running = p['contact_mass_kg'] + p['wheelset_mass_kg'] + p['bogie_mass_kg']
    loads = p['gravity_mps2'] * np.array(
        [running + p['car_body_mass_kg']] * 4 + [WAGON_TARE_MASS_KG / 8.0] * 4)
    behind = np.array(consist.axle_positions_m) - consist.axle_positions_m[0]
    spacing = p['sleeper_spacing_m']
    x31 = 30 * spacing
    shift = (100 - 30) * spacing        # the long track's sleeper 101 is the section's 31
    front = train.axle(1).wheel_position + 0.0
    held = slots[:, 0] == 0
    x_front = np.where(held, front, np.nan)
    for centre in (0.5 * (behind[3] + behind[4]), 0.5 * (behind[2] + behind[3])):
        row = int(np.nanargmin(np.abs(x_front - (x31 + centre))))
        x_f = x_front[row]
        reference = static_pad_forces(p, x_f - behind + shift, loads)[70 + 26:70 + 36]
        np.testing.assert_allclose(train.pad_force[row, SITE], reference, rtol=0,
                                   atol=0.02 * reference.max())


def test_a_train_around_a_flatted_wagon_changes_not_its_impacts(tmp_path):
    """The flatted wheel's impacts over the site: as its wagon's alone, within 3 %.

    The wagon with an 80 mm flat on axle 2 between a loaded and an empty
    wagon, and the same wagon as a one-wagon train, at 100 km/h with its
    flat at the same places: the neighbouring bogies change the wheels'
    quasi-static load only (a few hundred newtons through the rail), and the
    impact (the contact force's peaks, several hundred kN) by less than the
    issue's 3 %.
    """
    p = wagon_params()
    flatted = '{type: wagon, axle_flat_lengths_mm: [0, 80, 0, 0]}'
    alone = consist_file(tmp_path, 'alone', [flatted])
    sound = 'axle_flat_lengths_mm: [0, 0, 0, 0]'
    mixed = consist_file(tmp_path, 'mixed', ['{type: wagon, %s}' % sound, flatted,
                                             '{type: wagon, load: empty, %s}' % sound])
    angle = 1.0
    _, (solo, solo_slots) = train_run(p, alone, [0.0, angle, 0.0, 0.0], 80.0)
    _, (train, slots) = train_run(p, mixed, [0.0] * 5 + [angle] + [0.0] * 6, 80.0)
    site = (26 * p['sleeper_spacing_m'], 35 * p['sleeper_spacing_m'])

    def impacts(record, slot_map, wheel):
        peaks = {}
        for w in range(slot_map.shape[1]):
            mine = slot_map[:, w] == wheel
            x = record.axle(w + 1).wheel_position
            force = record.axle(w + 1).contact_force
            over = mine & (x > site[0]) & (x < site[1]) & (force > 2.5e5)
            for i in np.flatnonzero(over):
                key = round(x[i] / (2 * math.pi * p['wheel_radius_m']))
                peaks[key] = max(peaks.get(key, 0.0), force[i])
        return peaks

    ours, theirs = impacts(train, slots, 5), impacts(solo, solo_slots, 1)
    assert len(theirs) >= 1 and sorted(ours) == sorted(theirs)
    for key in theirs:
        assert ours[key] == pytest.approx(theirs[key], rel=0.03)


def test_a_long_train_holds_a_few_slots_and_every_wheel_passes(tmp_path):
    """Twenty wagons take turns in the same few slots; each wheel is in one slot at a time."""
    p = wagon_params(speed_kmh=120.0)
    consist = consist_file(tmp_path, 'twenty',
                           ['{type: wagon, count: 20, axle_flat_lengths_mm: [0, 0, 0, 0]}'])
    sim, (train, slots) = train_run(p, consist)
    assert sim.n_slots == 3 and slots.shape[1] == 12
    assert set(np.unique(slots)) == set(range(-1, 80))
    for row in slots[::500]:
        held = row[row >= 0]
        assert held.size == np.unique(held).size
    # each row's map says where the wheels are: a held wheel is where the train puts it
    front = consist.axle_positions_m[0]
    for w in range(12):
        mine = slots[:, w] >= 0
        x = train.axle(w + 1).wheel_position[mine]
        behind = np.array(consist.axle_positions_m)[slots[mine, w]] - front
        expected = sim.ramp[0] + p['speed_kmh'] / 3.6 * train.t[mine]
        np.testing.assert_allclose(x + behind, expected, rtol=0, atol=1e-9)
    wheel_of_axle_1 = slots[:, 0]
    assert (np.diff(wheel_of_axle_1[wheel_of_axle_1 >= 0]) >= 0).all()
    # a loaded bogie's static pad force is 34.9 kN (the one-wagon test); at 120 km/h
    # the site's stays within 40 % of it, and no row is left unwritten
    pad = train.pad_force[:, 30]
    assert np.isfinite(train.rows).all()
    assert 0.6 * 34.9e3 < pad.max() < 1.4 * 34.9e3


def test_a_flat_strikes_on_the_section_only(tmp_path):
    """An 80 mm flat hits the flexible section and rolls round on the support beyond it.

    On the exit support its impacts would be about twice the track's
    (docs/MODEL.md, "Flats outside the section"); taken off at the exit
    ramp, the wheel carries its static load there, with the wagon's body
    swaying (1.5 times the static load bounds that with room: the sound
    wheels reach 1.2 over the section at this speed).
    """
    p = wagon_params(speed_kmh=90.0)
    consist = consist_file(tmp_path, 'flat',
                           ['{type: wagon, axle_flat_lengths_mm: [0, 80, 0, 0]}'])
    sim, (record, slots) = train_run(p, consist, None, 80.0)
    static = sim.start_passage(consist, 90.0).wheels.loads[1]
    mine = slots == 1
    x = record.every_wheel('wheel_position')[mine]
    force = record.every_wheel('contact_force')[mine]
    on = (x > sim.ramp[1]) & (x < sim.ramp[2])
    beyond = x > sim.ramp[2] + 2 * math.pi * p['wheel_radius_m']   # a turn to clear the window
    assert force[on].max() > 3.0 * static                # impacts on the section
    assert beyond.sum() > 1000 and force[beyond].max() < 1.5 * static
