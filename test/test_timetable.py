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

"""Tests of the timetable (wheelflat_ros.schema.timetable): its file, its trains, their draws."""

from concurrent.futures import ThreadPoolExecutor
import dataclasses
import os
import pickle
import subprocess
import sys

import numpy as np
import pytest
from wheelflat_ros import schema
from wheelflat_ros.schema import ParameterError

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXAMPLE = os.path.join(ROOT, 'config', 'timetables', 'day_mixed.yaml')
TRAINS = os.path.join(ROOT, 'config', 'trains')
SOUND = 'axle_flat_lengths_mm: [0, 0, 0, 0]'
SECRET = 'zq7secretvalue'
#: Two sound wagons, the train file most tests play.
SOUND_TRAIN = f'vehicles:\n  - {{type: wagon, count: 2, {SOUND}}}\n'


def write(folder, name, text):
    """Write ``text`` as ``folder/name`` (folders made) and return its path."""
    path = folder / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding='utf-8')
    return str(path)


def timetable(tmp_path, trains, head='seed: 3\n', train_file=SOUND_TRAIN):
    """Write sound.yaml and a timetable of ``trains`` (the list's lines) beside it."""
    write(tmp_path, 'sound.yaml', train_file)
    return write(tmp_path, 'day.yaml', f'{head}trains:\n{trains}')


def error_of(path, params=None):
    """Return the one-line message of the ParameterError that read_timetable raises."""
    with pytest.raises(ParameterError) as info:
        schema.read_timetable(path, params)
    message = str(info.value)
    assert '\n' not in message, f'message is not one line: {message!r}'
    assert message.startswith(f"parameter 'timetable_file': file {path!r}"), message
    return message


def same_but_number(a, b):
    """Return whether two scheduled trains are equal but for their number and cycle."""
    return dataclasses.replace(a, number=0, cycle=0) == dataclasses.replace(b, number=0, cycle=0)


# -- the file -------------------------------------------------------------------

def test_the_example_loads():
    day = schema.read_timetable(EXAMPLE)
    assert day.seed == 7 and len(day.entries) >= 3
    names = set()
    for entry in day.entries:
        names.add(os.path.basename(entry.consist.path))
        # the consist is the train file's own, read from config/trains
        assert os.path.samefile(os.path.dirname(entry.consist.path), TRAINS)
        assert entry.consist == schema.read_consist(entry.consist.path)
        assert 3 <= len(entry.consist.vehicles) <= 5
        assert 60 <= entry.speed_kmh - entry.speed_jitter_kmh
        assert entry.speed_kmh + entry.speed_jitter_kmh <= 100
        assert 60 <= entry.headway_s <= 120
    assert names == {'short_loaded.yaml', 'short_mixed.yaml', 'mixed_freight.yaml'}
    for k in range(2 * len(day.entries)):
        train = day.train(k)
        assert len(train.flat_angles_deg) == train.consist.axle_count


def test_the_short_train_files():
    loaded = schema.read_consist(os.path.join(TRAINS, 'short_loaded.yaml'))
    assert [v.load for v in loaded.vehicles] == ['loaded'] * 3
    assert all(v.axle_flat_lengths_mm == (0.0,) * 4 for v in loaded.vehicles)
    mixed = schema.read_consist(os.path.join(TRAINS, 'short_mixed.yaml'))
    assert len(mixed.vehicles) == 4
    assert {v.load for v in mixed.vehicles} == {'loaded', 'empty'}
    flats = [x for v in mixed.vehicles for x in v.axle_flat_lengths_mm if x > 0.0]
    assert flats == [80.0]


def test_consist_paths_are_relative_to_the_timetables_folder(tmp_path, monkeypatch):
    write(tmp_path, 'trains/a.yaml', SOUND_TRAIN)
    write(tmp_path, 'elsewhere/a.yaml', f'vehicles:\n  - {{type: wagon, {SOUND}}}\n')
    absolute = str(tmp_path / 'trains' / 'a.yaml')
    write(tmp_path, 'days/day.yaml', 'trains:\n'
          '  - {consist: ../trains/a.yaml, speed_kmh: 80, headway_s: 60}\n'
          f'  - {{consist: {absolute}, speed_kmh: 80, headway_s: 60}}\n')
    # read from another folder, by a path relative to it: still the file beside the timetable
    monkeypatch.chdir(tmp_path / 'elsewhere')
    day = schema.read_timetable(os.path.join('..', 'days', 'day.yaml'))
    assert [len(e.consist.vehicles) for e in day.entries] == [2, 2]
    assert os.path.samefile(day.entries[0].consist.path, absolute)
    # a name that exists in the working folder, but not beside the timetable, is not found
    write(tmp_path, 'days/other.yaml', 'trains:\n'
          '  - {consist: a.yaml, speed_kmh: 80, headway_s: 60}\n')
    message = error_of(os.path.join('..', 'days', 'other.yaml'))
    assert 'line 2: consist: ' in message and 'No such file' in message


def test_a_train_file_used_twice_is_read_once(tmp_path):
    day = schema.read_timetable(timetable(
        tmp_path, '  - {consist: sound.yaml, speed_kmh: 80, headway_s: 60}\n'
                  '  - {consist: sound.yaml, speed_kmh: 90, headway_s: 60}\n'))
    assert day.entries[0].consist is day.entries[1].consist
    assert [e.line for e in day.entries] == [3, 4]


def test_inline_vehicles(tmp_path):
    path = timetable(tmp_path, '  - speed_kmh: 60\n'
                               '    headway_s: 30\n'
                               '    vehicle_types:\n'
                               '      wagon: {length_over_couplers_m: 14.0}\n'
                               '    vehicles:\n'
                               f'      - {{type: wagon, load: empty, {SOUND}}}\n'
                               '      - {type: wagon, axle_flat_lengths_mm: [0, 0, 0, 50]}\n'
                               '  - {consist: sound.yaml, speed_kmh: 80, headway_s: 60}\n')
    inline, from_file = schema.read_timetable(path).entries
    consist = inline.consist
    assert consist.path == path and inline.line == 3
    assert [v.line for v in consist.vehicles] == [8, 9]      # the timetable's lines
    assert [v.load for v in consist.vehicles] == ['empty', 'loaded']
    # 14.0 m over the couplers, bogies 8.65 m apart, 1.85 m wheelbase: 1.75 m overhang
    assert consist.vehicles[1].front_m == pytest.approx(14.0)
    assert consist.vehicles[0].axle_positions_m == pytest.approx((1.75, 3.6, 10.4, 12.25))
    assert consist.vehicles[1].axle_flat_lengths_mm == (0.0, 0.0, 0.0, 50.0)
    assert (inline.speed_kmh, inline.headway_s) == (60.0, 30.0)
    assert len(from_file.consist.vehicles) == 2


def test_defaults_of_an_entry(tmp_path):
    day = schema.read_timetable(timetable(
        tmp_path, '  - {consist: sound.yaml, speed_kmh: 80, headway_s: 60}\n', head=''))
    entry, = day.entries
    assert day.seed == 0
    assert (entry.speed_jitter_kmh, entry.flat_angles) == (0.0, 'random')
    assert (entry.random_flat_probability, entry.random_flat_length_mm) == (0.0, None)


def test_the_timetable_is_immutable(tmp_path):
    day = schema.read_timetable(timetable(
        tmp_path, '  - {consist: sound.yaml, speed_kmh: 80, headway_s: 60}\n'))
    with pytest.raises(dataclasses.FrozenInstanceError):
        day.seed = 4
    with pytest.raises(dataclasses.FrozenInstanceError):
        day.train(0).speed_kmh = 1.0
    assert isinstance(day.entries, tuple)
    assert isinstance(day.train(0).flat_angles_deg, tuple)


def test_the_schema_exports_it():
    for name in ('read_timetable', 'Timetable', 'TimetableEntry', 'ScheduledTrain'):
        assert name in schema.__all__ and hasattr(schema, name)


# -- bad input ------------------------------------------------------------------

GOOD = '  - {consist: sound.yaml, speed_kmh: 80, headway_s: 60}\n'
#: A good train whose next key is the bad one (line 4 of the file: seed, trains, GOOD).
KEYS = '  - consist: sound.yaml\n    speed_kmh: 80\n    headway_s: 60\n'


@pytest.mark.parametrize('trains, line, words', [
    (GOOD + '  - {consist: sound.yaml, speed_kmh: 0, headway_s: 60}\n', 4,
     'speed_kmh: allowed a finite number in [1, 300], out of range'),
    (GOOD + KEYS.replace('80', '301'), 5, 'speed_kmh: allowed a finite number in [1, 300]'),
    (GOOD + KEYS.replace('80', '.nan'), 5, 'not finite'),
    (GOOD + KEYS.replace('60', '-1'), 6, 'headway_s: allowed a finite number in [0, 86400]'),
    (GOOD + KEYS.replace('60', SECRET), 6, 'headway_s: allowed a finite number in [0, 86400], '
     'not a number'),
    (GOOD + KEYS + '    speed_jitter_kmh: -1\n', 7, 'speed_jitter_kmh: allowed a finite number '
     'in [0, 299]'),
    (GOOD + KEYS + f'    flat_angles: {SECRET}\n', 7, 'flat_angles: allowed random, file'),
    (GOOD + KEYS + '    random_flats: {probability: 1.5, length_mm: [30, 80]}\n', 7,
     'random_flats: probability: allowed a finite number in [0, 1]'),
    (GOOD + KEYS + '    random_flats:\n      probability: 0.1\n      length_mm: [80, 30]\n', 9,
     'lo <= hi; lo > hi here'),
    (GOOD + KEYS + '    random_flats: {probability: 0.1, length_mm: [0, 401]}\n', 7,
     'random_flats: length_mm: allowed a finite number in [0, 400], out of range'),
    (GOOD + KEYS + '    random_flats: {probability: 0.1, length_mm: 50}\n', 7,
     'allowed a list [lo, hi] of two flat lengths in [0, 400] mm'),
    (GOOD + KEYS + '    random_flats: {probability: 0.1}\n', 7, 'random_flats needs length_mm'),
    (GOOD + KEYS + '    random_flats: {probability: 0.1, lenght_mm: [1, 2]}\n', 7,
     "random_flats: unknown key 'lenght_mm' (did you mean length_mm?)"),
    (GOOD + '  - {consist: sound.yaml, headway_s: 60}\n', 4, 'a train needs speed_kmh'),
    (GOOD + KEYS.replace('    headway_s: 60\n', ''), 4, 'a train needs headway_s'),
    (GOOD + '  - {speed_kmh: 80, headway_s: 60}\n', 4, 'a train needs consist: (a train file) '
     'or vehicles:'),
    (GOOD + KEYS + f'    vehicles: [{{type: wagon, {SOUND}}}]\n', 7, 'not both'),
    (GOOD + KEYS + '    vehicle_types: {wagon: {tare_mass_kg: 20000}}\n', 7,
     'vehicle_types only with vehicles'),
    (GOOD + '  - {consist: 5, speed_kmh: 80, headway_s: 60}\n', 4,
     'consist: allowed the path of a train file'),
    (GOOD + KEYS + '    zzq: 1\n', 7, "a train: unknown key 'zzq'; allowed consist, vehicles"),
    (GOOD + KEYS + f'    {SECRET * 4}: 1\n', 7, 'a train: a key that is not one of consist'),
    (GOOD + KEYS + '    speed: 1\n', 7, "unknown key 'speed' (did you mean speed_kmh?)"),
    (GOOD + '  - a train\n', 4, 'a train must be a mapping of consist, vehicles'),
    (GOOD + '  - speed_kmh: 80\n    headway_s: 60\n    vehicles:\n'
     f'      - {{type: {SECRET}, {SOUND}}}\n', 7, 'type: allowed wagon'),
    (GOOD + '  - speed_kmh: 80\n    headway_s: 60\n    vehicles: []\n', 6, 'non-empty list'),
    ('', 2, "'trains' must be a non-empty list of trains"),
    ('  a: b\n', 3, "'trains' must be a non-empty list of trains"),
    (GOOD * 1001, 1003, 'more than 1000 trains'),
])
def test_bad_files_name_the_line_and_what_is_allowed(tmp_path, trains, line, words):
    message = error_of(timetable(tmp_path, trains))
    assert f' line {line}: ' in message, message
    assert words in message, message
    assert SECRET not in message


@pytest.mark.parametrize('text, line, words', [
    ('seed: -1\ntrains: []\n', 1, 'seed: allowed an integer in [0, 2147483647], out of range'),
    ('seed: 1.5\ntrains: []\n', 1, 'seed: allowed an integer in [0, 2147483647], not an integer'),
    (f'seed: {SECRET}\n', 1, 'not a number'),
    ('seed: 1\n', 1, "no 'trains:' list"),
    (f'train:\n{GOOD}', 1, "the file: unknown key 'train' (did you mean trains?)"),
    (f'- {GOOD}', 1, 'the file must be a mapping of seed, trains'),
    ('seed: 1\ntrains: a\n---\ntrains: b\n', 3, 'not valid YAML (one YAML document with a '
     'trains: list is expected)'),
])
def test_bad_tops_name_the_line(tmp_path, text, line, words):
    write(tmp_path, 'sound.yaml', SOUND_TRAIN)
    message = error_of(write(tmp_path, 'day.yaml', text))
    assert f' line {line}: ' in message, message
    assert words in message and SECRET not in message, message


def test_a_bad_train_file_names_both_files_and_lines(tmp_path):
    bad = write(tmp_path, 'bad.yaml', f'# a train\nvehicles:\n  - {{type: {SECRET}, {SOUND}}}\n')
    path = timetable(tmp_path, GOOD + '  - {consist: bad.yaml, speed_kmh: 80, headway_s: 60}\n')
    message = error_of(path)
    assert f'line 4: consist: file {bad!r} line 3: type: allowed wagon' in message, message
    assert SECRET not in message
    write(tmp_path, 'empty.yaml', '# nothing\n')
    message = error_of(timetable(tmp_path, GOOD + '  - consist: empty.yaml\n'
                                                  '    speed_kmh: 80\n    headway_s: 60\n'))
    assert 'line 4: consist: file ' in message and 'empty (nothing or only comments)' in message
    message = error_of(timetable(tmp_path, '  - {consist: ., speed_kmh: 80, headway_s: 60}\n'))
    assert 'line 3: consist: ' in message and 'not a regular file' in message


def test_unreadable_and_oversized_timetables(tmp_path):
    assert 'No such file' in error_of(str(tmp_path / 'missing.yaml'))
    assert 'empty (nothing or only comments)' in error_of(write(tmp_path, 'e.yaml', '# x\n'))
    big = write(tmp_path, 'big.yaml', '#' * (1 << 20) + '\ntrains: []\n')
    assert 'larger than 1 MB, refused' in error_of(big)


# -- the trains of the day and their draws ----------------------------------------

RANDOM = ('  - {consist: sound.yaml, speed_kmh: 80, headway_s: 60, speed_jitter_kmh: 10,\n'
          '     random_flats: {probability: 0.3, length_mm: [20, 60]}}\n'
          '  - {consist: sound.yaml, speed_kmh: 120, headway_s: 90}\n')


def test_train_numbers_cycle_through_the_entries(tmp_path):
    day = schema.read_timetable(timetable(tmp_path, RANDOM))
    trains = [day.train(k) for k in range(5)]
    assert [(t.number, t.cycle, t.entry_index) for t in trains] == [
        (0, 0, 0), (1, 0, 1), (2, 1, 0), (3, 1, 1), (4, 2, 0)]
    assert [t.headway_s for t in trains] == [60.0, 90.0, 60.0, 90.0, 60.0]
    assert day.train(np.int64(3)) == trains[3]
    with pytest.raises(ValueError):
        day.train(-1)
    with pytest.raises(TypeError):
        day.train(1.0)


def test_a_train_is_the_same_wherever_it_is_computed(tmp_path):
    path = timetable(tmp_path, RANDOM)
    day = schema.read_timetable(path)
    ks = list(range(12))
    here = [day.train(k) for k in ks]
    # twice, in another order, from another read of the file, in threads
    assert [day.train(k) for k in reversed(ks)] == here[::-1]
    assert [schema.read_timetable(path).train(k) for k in ks] == here
    with ThreadPoolExecutor(4) as pool:
        assert list(pool.map(day.train, ks)) == here
    # pickled, as a worker process or a Dask worker receives it
    assert [pickle.loads(pickle.dumps(day)).train(k) for k in ks] == here
    # in another process: the same floats, to the last bit (repr round-trips)
    code = ('import sys\nfrom wheelflat_ros import schema\n'
            'day = schema.read_timetable(sys.argv[1])\n'
            'for k in range(12):\n    print(repr(day.train(k)))\n')
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [ROOT] + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]))
    out = subprocess.run([sys.executable, '-c', code, path], capture_output=True, text=True,
                         env=env, cwd=str(tmp_path), timeout=120, check=True).stdout
    assert out.splitlines() == [repr(t) for t in here]


def test_cycles_differ_when_there_are_random_parts(tmp_path):
    day = schema.read_timetable(timetable(tmp_path, RANDOM))
    first, second = day.train(0), day.train(2)          # entry 0, cycles 0 and 1
    assert first.speed_kmh != second.speed_kmh
    assert first.flat_angles_deg != second.flat_angles_deg
    # another seed, another day
    other = schema.read_timetable(timetable(tmp_path, RANDOM, head='seed: 4\n'))
    assert other.train(0).speed_kmh != first.speed_kmh


def test_no_randomness_no_difference_between_cycles(tmp_path):
    day = schema.read_timetable(timetable(
        tmp_path, '  - {consist: sound.yaml, speed_kmh: 80, headway_s: 60, flat_angles: file}\n'
                  '  - {consist: sound.yaml, speed_kmh: 90, headway_s: 60, flat_angles: file,\n'
                  '     random_flats: {probability: 0, length_mm: [20, 60]}}\n'))
    for index in range(2):
        trains = [day.train(index + 2 * cycle) for cycle in range(6)]
        assert all(same_but_number(t, trains[0]) for t in trains)
        assert trains[0].speed_kmh == (80.0, 90.0)[index]
        assert trains[0].consist is day.entries[index].consist
        assert trains[0].flatted_axles == ()


def test_the_draws_follow_the_documented_order(tmp_path):
    # speed first, then two uniforms per wheel (chance, length), then one angle per wheel
    day = schema.read_timetable(timetable(tmp_path, RANDOM, head='seed: 11\n'))
    entry = day.entries[0]
    wheels = entry.consist.axle_count
    for k in (0, 2, 4):
        cycle = k // 2
        rng = np.random.default_rng(np.random.SeedSequence([11, cycle, 0]))
        u = rng.random()
        chance, length = rng.random((wheels, 2)).T
        angles = 360.0 * rng.random(wheels)
        train = day.train(k)
        assert train.speed_kmh == pytest.approx(80.0 + 10.0 * (2.0 * u - 1.0), abs=1e-12)
        assert train.flat_angles_deg == pytest.approx(angles, abs=1e-12)
        lengths = [x for v in train.consist.vehicles for x in v.axle_flat_lengths_mm]
        expected = np.where(chance < 0.3, 20.0 + 40.0 * length, 0.0)
        assert lengths == pytest.approx(expected, abs=1e-12)


def test_the_speed_lies_within_the_jitter_and_the_allowed_range(tmp_path):
    day = schema.read_timetable(timetable(
        tmp_path, '  - {consist: sound.yaml, speed_kmh: 80, headway_s: 1, speed_jitter_kmh: 10}\n'
                  '  - {consist: sound.yaml, speed_kmh: 296, headway_s: 1, speed_jitter_kmh: 9}\n'
                  '  - {consist: sound.yaml, speed_kmh: 3, headway_s: 1, speed_jitter_kmh: 5}\n'))
    speeds = np.array([[day.train(3 * c + i).speed_kmh for i in range(3)] for c in range(300)])
    middle, top, bottom = speeds.T
    assert middle.min() >= 70.0 and middle.max() <= 90.0
    assert middle.min() < 72.0 and middle.max() > 88.0        # the whole band is used
    assert abs(middle.mean() - 80.0) < 1.0                    # uniform: 80 +- 10/sqrt(3 * 300)
    # 296 +- 9 is clipped at 300: 5/18 of the draws; 3 +- 5 at 1: 3/10 of them
    assert top.max() == 300.0 and top.min() >= 287.0
    assert 0.18 < np.mean(top == 300.0) < 0.38
    assert bottom.min() == 1.0 and bottom.max() <= 8.0
    assert 0.2 < np.mean(bottom == 1.0) < 0.4


def test_random_flats_with_probability_one_and_zero(tmp_path):
    train_file = ('vehicles:\n'
                  f'  - {{type: wagon, flat_shape: rounded, {SOUND}}}\n'
                  '  - {type: wagon, axle_flat_lengths_mm: [0, 0, 100, 0]}\n')
    day = schema.read_timetable(timetable(
        tmp_path, '  - {consist: sound.yaml, speed_kmh: 80, headway_s: 60,\n'
                  '     random_flats: {probability: 1, length_mm: [30, 80]}}\n'
                  '  - {consist: sound.yaml, speed_kmh: 80, headway_s: 60,\n'
                  '     random_flats: {probability: 0, length_mm: [30, 80]}}\n',
        train_file=train_file))
    own = day.entries[0].consist
    for cycle in range(20):
        every = day.train(2 * cycle)
        assert every.flatted_axles == tuple((v, a) for v in range(2) for a in range(4))
        first, second = every.consist.vehicles
        lengths = first.axle_flat_lengths_mm + second.axle_flat_lengths_mm[:2] \
            + second.axle_flat_lengths_mm[3:]
        assert all(30.0 <= x <= 80.0 for x in lengths)
        assert second.axle_flat_lengths_mm[2] == 100.0         # its own flat kept
        assert first.flat_shapes == ('rounded',) * 4 and second.flat_shapes is None
        assert dataclasses.replace(first, axle_flat_lengths_mm=(0.0,) * 4) == own.vehicles[0]
        none = day.train(2 * cycle + 1)
        assert none.flatted_axles == ((1, 2),)
        assert none.consist == own
    # the lengths spread over the range, not one value
    drawn = [day.train(2 * c).consist.vehicles[0].axle_flat_lengths_mm[0] for c in range(20)]
    assert max(drawn) - min(drawn) > 25.0


def test_random_flats_are_about_as_frequent_as_the_probability(tmp_path):
    day = schema.read_timetable(timetable(
        tmp_path, '  - {consist: sound.yaml, speed_kmh: 80, headway_s: 60,\n'
                  '     random_flats: {probability: 0.25, length_mm: [40, 40]}}\n'))
    flats = [len(day.train(k).flatted_axles) for k in range(200)]      # 8 wheels a train
    assert 0.2 < sum(flats) / (8 * 200) < 0.3
    assert all(x == 40.0 for v in day.train(0).consist.vehicles
               for x in v.axle_flat_lengths_mm if x > 0.0)


def test_file_angles_are_the_consists_or_the_parameter_sets(tmp_path):
    train_file = ('vehicles:\n'
                  '  - {type: wagon, axle_flat_lengths_mm: [0, 50, 0, 0],\n'
                  '     axle_flat_angles_deg: [0, 90, 180, 270]}\n'
                  f'  - {{type: wagon, {SOUND}}}\n')
    path = timetable(tmp_path, '  - {consist: sound.yaml, speed_kmh: 80, headway_s: 60,\n'
                               '     flat_angles: file}\n', train_file=train_file)
    # the second wagon gives none: flat_angle_deg's default, 180, for each wheel
    assert schema.read_timetable(path).train(0).flat_angles_deg == (
        0.0, 90.0, 180.0, 270.0, 180.0, 180.0, 180.0, 180.0)
    params = schema.defaults('wagon')
    params['axle_flat_angles_deg'] = [10.0, 20.0, 30.0, 40.0]
    assert schema.read_timetable(path, params).train(3).flat_angles_deg == (
        0.0, 90.0, 180.0, 270.0, 10.0, 20.0, 30.0, 40.0)
    quarter = schema.defaults('quarter')
    quarter['flat_angle_deg'] = 45.0
    assert schema.read_timetable(path, quarter).train(1).flat_angles_deg[4:] == (45.0,) * 4
    # random angles instead: every wheel its own, in [0, 360)
    day = schema.read_timetable(timetable(tmp_path, GOOD, train_file=train_file))
    angles = [a for k in range(50) for a in day.train(k).flat_angles_deg]
    assert all(0.0 <= a < 360.0 for a in angles) and len(set(angles)) == len(angles)
    assert min(angles) < 20.0 and max(angles) > 340.0


def test_from_consist(tmp_path):
    consist = schema.read_consist(write(tmp_path, 'sound.yaml', SOUND_TRAIN))
    day = schema.Timetable.from_consist(consist, 90.0, 30.0, seed=5)
    entry, = day.entries
    assert (day.path, day.seed, entry.consist, entry.flat_angles) == (
        consist.path, 5, consist, 'file')
    trains = [day.train(k) for k in range(4)]
    assert all(same_but_number(t, trains[0]) for t in trains)
    assert trains[0].speed_kmh == 90.0 and trains[0].headway_s == 30.0
    assert trains[0].flat_angles_deg == (180.0,) * 8 and trains[0].flatted_axles == ()
    for bad in (dict(speed_kmh=0.0), dict(headway_s=float('nan')), dict(seed=-1)):
        args = {'speed_kmh': 90.0, 'headway_s': 30.0, 'seed': 0, **bad}
        with pytest.raises(ParameterError, match=next(iter(bad))):
            schema.Timetable.from_consist(consist, **args)
