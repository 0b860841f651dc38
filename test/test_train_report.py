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

"""The site's report of a whole train (wayside.train_report) and its statuses.

A short train runs through the train solver and is sampled as the bag
recorder samples a passage (topics.chunks.make_chunk on the node's
sampling plan); the references are the consist itself (which car is
loaded, which axle is flatted), the wheel loads worked out by hand, and
the single-wagon path (solver.simulation with wayside.report.run_report).
"""

import math

import numpy as np
import pytest

from wheelflat_ros.schema import defaults, resolve
from wheelflat_ros.schema.consist import read_consist, WAGON_TARE_MASS_KG
from wheelflat_ros.solver.simulation import Simulation
from wheelflat_ros.solver.train import TrainSimulation
from wheelflat_ros.topics.chunks import make_chunk, passage_info
from wheelflat_ros.topics.report import STALE, train_report_statuses, WARN
from wheelflat_ros.wayside.report import run_report
from wheelflat_ros.wayside.sampling import sampling_plan
from wheelflat_ros.wayside.train_report import TrainReporter

#: Below the flatted wheel's detected peak (about 310 kN), above every other's (under 160).
WARN_KN = 250.0
SOUND = 'axle_flat_lengths_mm: [0, 0, 0, 0]'
FLATTED = 'axle_flat_lengths_mm: [0, 80, 0, 0]'
#: Car 1 empty, car 2 with an 80 mm flat on axle 2, cars 3 and 4 sound: car 4
#: takes the slot car 1 left (three slots).
TRAIN = ['{type: wagon, load: empty, %s}' % SOUND, '{type: wagon, %s}' % FLATTED,
         '{type: wagon, count: 2, %s}' % SOUND]


def consist_file(tmp_path, params, name, lines):
    path = tmp_path / f'{name}.yaml'
    path.write_text('vehicles:\n' + ''.join(f'  - {line}\n' for line in lines))
    return read_consist(str(path), params)


def run_pieces(sim, consist, angles=None):
    """Run a passage at the set's speed; return it and its (record, slot map) chunks."""
    p, plan = sim.params, sampling_plan(sim.params)
    passage = sim.start_passage(consist, p['speed_kmh'], angles)
    pieces = []
    while not passage.done:
        before = passage.steps
        pieces.append(passage.advance(2000, record_every=plan.record_step,
                                      friction_every=plan.sample_step, record_phase=0))
        if passage.steps == before:
            break
    return passage, pieces


def report_of(sim, passage, pieces, t_cut=math.inf):
    """Feed a TrainReporter the chunks make_chunk makes (the rows up to ``t_cut`` only)."""
    p, plan = sim.params, sampling_plan(sim.params)
    columns = [j - 1 for j in p['instrumented_sleepers']]
    angles = passage.wheels.angles
    info = passage_info(passage.index, 0, p, passage.model, float(angles[0]), angles)
    reporter = TrainReporter(p, sim.model, passage)
    samples = []
    for record, slot_map in pieces:
        rows = np.flatnonzero(record.t <= t_cut)
        if rows.size == 0:
            break
        record, slot_map = record.take(rows), slot_map[rows]
        chunk = make_chunk(record, 1, info, plan, columns, False, 0.0, rows.size)
        reporter.add(record, slot_map, chunk)
        samples.append(np.array(chunk.wheel_position))
    return reporter.reports(), np.concatenate(samples)


@pytest.fixture(scope='module')
def train(tmp_path_factory):
    p = resolve(dict(defaults('wagon'), axle_flat_lengths_mm=[0, 80, 0, 0],
                     report_warn_kn=WARN_KN))
    consist = consist_file(tmp_path_factory.mktemp('train'), p, 'four', TRAIN)
    sim = TrainSimulation(p, consist.types[0], 80.0)
    passage, pieces = run_pieces(sim, consist)
    return sim, consist, passage, pieces, report_of(sim, passage, pieces)[0]


def test_every_wheel_is_reported_front_to_back_with_its_car_and_load(train):
    """One report per axle, keyed car, axle, axle_in_train; truth loads the hand's."""
    sim, consist, passage, pieces, report = train
    slot_0 = np.concatenate([slot_map[:, 0] for _, slot_map in pieces])
    assert {0, 12} <= set(slot_0.tolist())          # car 4 reuses car 1's slot
    assert [(r.car, r.axle_in_car, r.axle_in_train) for r in report.wheels] == \
        [(c, a, 4 * (c - 1) + a) for c in range(1, 5) for a in range(1, 5)]
    assert report.cars == 4 and report.axle_count == 16 and report.measured == 16
    p = sim.params
    running = p['contact_mass_kg'] + p['wheelset_mass_kg'] + p['bogie_mass_kg']
    loaded = p['gravity_mps2'] * (running + p['car_body_mass_kg'])
    empty = p['gravity_mps2'] * WAGON_TARE_MASS_KG / 8.0
    for r in report.wheels:
        keys = [k for k, _ in r.key_values()]
        assert keys[:3] == ['car', 'axle', 'axle_in_train'] and keys.count('axle') == 1
        assert r.load == consist.vehicles[r.car - 1].load
        assert r.flat_length_mm == (80.0 if (r.car, r.axle_in_car) == (2, 2) else 0.0)
        assert r.wheel.truth_mean_load_kn == pytest.approx(
            1e-3 * (empty if r.car == 1 else loaded), rel=1e-9)
        # the detector's nominal load (the median over the zone) within 1 % of the static
        assert r.wheel.mean_load_kn == pytest.approx(r.wheel.truth_mean_load_kn, rel=0.01)
        assert r.wheel.speed_kmh == pytest.approx(100.0, rel=0.01)
    assert report.speed_kmh == pytest.approx(100.0, rel=0.01)
    assert report.truth_speed_kmh == pytest.approx(100.0, rel=1e-12)


def test_the_flatted_wheel_is_the_worst_and_the_statuses_say_so(train):
    """Car 2 axle 2: the largest peaks, detected and true; the only WARN; the train's level."""
    report = train[4]
    flatted = report.wheels[5]
    assert (flatted.car, flatted.axle_in_car) == (2, 2)
    others = [r for r in report.wheels if r is not flatted]
    assert flatted.wheel.truth_peak_load_kn > max(r.wheel.truth_peak_load_kn for r in others)
    assert flatted.wheel.peak_load_kn > max(r.wheel.peak_load_kn for r in others)
    assert flatted.level == 'WARN' and {r.level for r in others} == {'OK'}
    assert (report.level, report.worst_car, report.worst_axle) == ('WARN', 2, 2)
    assert report.worst_peak_load_kn == flatted.wheel.peak_load_kn
    statuses = train_report_statuses(report)
    assert len(statuses) == 17
    head = statuses[0]
    assert head.name == f'wheel impact load detector: train {report.train}'
    assert head.level == WARN and head.values[0] == ('train', str(report.train))
    assert head.message.startswith(f'train {report.train}: 4 cars, 16 axles, 100.0 km/h; '
                                   'worst WARN at car 2 axle 2 (')
    names = [s.name for s in statuses[1:]]
    assert names == [f'wheel impact load detector: car {c} axle {a}'
                     for c in range(1, 5) for a in range(1, 5)]
    assert statuses[6].level == WARN and statuses[6].message == flatted.line()
    assert [k for k, _ in statuses[6].values[:4]] == ['train', 'car', 'axle', 'axle_in_train']


def test_a_train_cut_short_leaves_its_last_wheels_unmeasured(train):
    """Stopped as car 3's first axle nears the zone: cars 3 and 4 not measured, STALE."""
    sim, consist, passage, pieces, _ = train
    zone_start = sim.model.bridge_x[0]
    behind = np.array(consist.axle_positions_m) - consist.axle_positions_m[0]
    t_cut = (zone_start - 0.2 + behind[8] - sim.ramp[0]) / passage.model.speed
    report, _ = report_of(sim, passage, pieces, t_cut)
    assert all(r.level for r in report.wheels[:4])
    assert all(r.level == '' and r.wheel.samples == 0 for r in report.wheels[8:])
    assert report.measured == sum(1 for r in report.wheels if r.level) < 16
    assert (report.worst_car, report.worst_axle) == (2, 2)
    assert [s.level for s in train_report_statuses(report)[9:]] == [STALE] * 8


def test_a_one_wagon_train_reports_as_the_wagon_alone(tmp_path, train):
    """Every number of the four wheels as the single-wagon path's, within 3 % (or 1 cm).

    The wagon of ``vehicle_model: wagon`` runs on its own from its static
    start and is reported by run_report from its record on the same grid
    of recorded steps (so the truth is over the same instants); the train's
    flat angles put its flat where the wagon's is and the samples fall at
    the same places.  The detector is the same function: what differs is
    the solution, and the two solutions' contact force peaks agree within
    3 % (test_trains: the entry over the ramps and the couplings the train
    drops); the detected loads inherit that bound.
    """
    sim = train[0]
    p = sim.params
    plan = sampling_plan(p)
    alone = Simulation(p).run()
    grid = np.flatnonzero((np.arange(alone.record.n_samples) + 1) % plan.record_step == 0)
    theirs = run_report(p, alone.model, alone.record.take(grid), alone.static_contact_forces,
                        plan.sample_step // plan.record_step)
    consist = consist_file(tmp_path, p, 'one', ['{type: wagon, %s}' % FLATTED])
    axles = np.array(consist.axle_positions_m) - consist.axle_positions_m[0]
    angles = (math.radians(p['flat_angle_deg'])
              + (p['start_position_m'] - axles) / p['wheel_radius_m'])
    passage, pieces = run_pieces(sim, consist, angles)
    report, x_samples = report_of(sim, passage, pieces)
    pick = grid[plan.sample_step // plan.record_step - 1::plan.sample_step // plan.record_step]
    x_alone = alone.record.axle(1).wheel_position[pick]
    assert np.min(np.abs(x_samples[:, None] - x_alone[None, :3]), axis=0).max() < 1e-9
    assert len(report.wheels) == len(theirs) == 4
    for ours, wagon in zip((r.wheel for r in report.wheels), theirs):
        assert (ours.axle, ours.level) == (wagon.axle, wagon.level)
        for name in ('speed_kmh', 'mean_load_kn', 'peak_load_kn', 'truth_peak_load_kn',
                     'truth_mean_load_kn'):
            assert getattr(ours, name) == pytest.approx(getattr(wagon, name), rel=0.03), name
        assert ours.impact_position_m == pytest.approx(wagon.impact_position_m, abs=0.01)


def test_the_reporter_refuses_samples_not_of_its_record(train):
    """A chunk whose times are not rows of its record, or a slot map not of its rows."""
    sim, _, passage, pieces, _ = train
    record, slot_map = pieces[0]
    plan = sampling_plan(sim.params)
    angles = passage.wheels.angles
    info = passage_info(passage.index, 0, sim.params, passage.model, float(angles[0]), angles)
    columns = [j - 1 for j in sim.params['instrumented_sleepers']]
    chunk = make_chunk(record, 1, info, plan, columns, False, 0.0, record.n_samples)
    reporter = TrainReporter(sim.params, sim.model, passage)
    with pytest.raises(ValueError, match='slot map'):
        reporter.add(record, slot_map[1:], chunk)
    chunk.t = [t + 0.5 * plan.dt for t in chunk.t]
    with pytest.raises(ValueError, match='not rows of its record'):
        reporter.add(record, slot_map, chunk)


def test_a_chunk_of_no_sample_adds_nothing_and_breaks_nothing():
    """A passage's last chunk can end before its first sample (fewer steps than a sample's)."""
    from wheelflat_ros.wayside.report import as_rows
    assert as_rows([], 0).shape == (0, 0)
    assert as_rows(np.zeros((0, 11)), 0).shape == (0, 11)
    assert as_rows(np.arange(6.0), 2).shape == (2, 3)
    with pytest.raises(ValueError):
        np.zeros((0, 11)).reshape(0, -1)         # what numpy does without it
