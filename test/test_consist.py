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

"""Tests of the train file (wheelflat_ros.schema.consist): the consist and its bad inputs."""

import dataclasses
import glob
import os

import pytest
from wheelflat_ros import schema
from wheelflat_ros.schema import ParameterError

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TRAINS = sorted(glob.glob(os.path.join(ROOT, 'config', 'trains', '*.yaml')))
SOUND = 'axle_flat_lengths_mm: [0, 0, 0, 0]'


def write(tmp_path, text, name='train.yaml'):
    """Write ``text`` as a train file and return its path."""
    path = tmp_path / name
    path.write_text(text, encoding='utf-8')
    return str(path)


def error_of(path):
    """Return the one-line message of the ParameterError that read_consist raises."""
    with pytest.raises(ParameterError) as info:
        schema.read_consist(path)
    message = str(info.value)
    assert '\n' not in message, f'message is not one line: {message!r}'
    assert f'file {path!r}' in message
    return message


def test_three_wagons_axle_positions(tmp_path):
    path = write(tmp_path, 'vehicles:\n'
                 f'  - {{type: wagon, {SOUND}}}\n'
                 '  - {type: wagon, axle_flat_lengths_mm: [0, 80, 0, 0]}\n'
                 f'  - {{type: wagon, {SOUND}}}\n')
    consist = schema.read_consist(path)
    # by hand: 13.92 m over the couplers, bogies 8.65 m apart, wheelbase 1.85 m;
    # the overhang to axle 1 is (13.92 - 8.65 - 1.85) / 2 = 1.71 m
    expected = []
    for wagon in range(3):
        front = 13.92 * wagon
        expected += [front + 1.71, front + 3.56, front + 10.36, front + 12.21]
    assert consist.axle_positions_m == pytest.approx(expected, abs=1e-12)
    assert consist.axle_count == 12 and consist.length_m == pytest.approx(41.76)
    # last axle of one wagon to the first of the next: 3.42 m (SITE_NOTES)
    assert consist.axle_positions_m[4] - consist.axle_positions_m[3] == pytest.approx(3.42)
    assert [v.axle_flat_lengths_mm for v in consist.vehicles] == [
        (0.0,) * 4, (0.0, 80.0, 0.0, 0.0), (0.0,) * 4]
    assert [v.line for v in consist.vehicles] == [2, 3, 4]


def test_spacings_follow_the_parameters_and_vehicle_types(tmp_path):
    params = schema.defaults('wagon')
    params['bogie_wheelbase_m'] = 2.0
    path = write(tmp_path, 'vehicle_types:\n  wagon: {length_over_couplers_m: 14.0}\n'
                 f'vehicles:\n  - {{type: wagon, {SOUND}}}\n')
    wagon = schema.read_consist(path, params).vehicles[0]
    assert wagon.axle_positions_m == pytest.approx((1.675, 3.675, 10.325, 12.325))


def test_count_expands(tmp_path):
    path = write(tmp_path, 'vehicles:\n'
                 f'  - {{type: wagon, count: 3, load: empty, {SOUND}}}\n'
                 '  - {type: wagon, axle_flat_lengths_mm: [10, 0, 0, 0]}\n'
                 f'  - {{type: wagon, count: 2, {SOUND}}}\n')
    consist = schema.read_consist(path)
    assert [v.load for v in consist.vehicles] == ['empty'] * 3 + ['loaded'] * 3
    assert [v.index for v in consist.vehicles] == list(range(6))
    assert [v.line for v in consist.vehicles] == [2, 2, 2, 3, 4, 4]
    assert [v.front_m for v in consist.vehicles] == pytest.approx([13.92 * i for i in range(6)])
    assert consist.vehicles[3].axle_flat_lengths_mm == (10.0, 0.0, 0.0, 0.0)


def test_masses(tmp_path):
    path = write(tmp_path, 'vehicles:\n'
                 f'  - {{type: wagon, load: loaded, {SOUND}}}\n'
                 f'  - {{type: wagon, load: empty, {SOUND}}}\n'
                 f'  - {{type: wagon, car_body_mass_kg: 5000, {SOUND}}}\n')
    loaded, empty, own = schema.read_consist(path).vehicles
    p = schema.defaults('wagon')
    running = p['contact_mass_kg'] + p['wheelset_mass_kg'] + p['bogie_mass_kg']
    assert loaded.car_body_mass_kg == p['car_body_mass_kg']
    assert empty.mass_kg == pytest.approx(23500.0)        # the tare, whole wagon
    assert empty.car_body_mass_kg == pytest.approx(23500.0 / 8 - running)
    assert (own.load, own.car_body_mass_kg) == ('mass', 5000.0)
    # an empty wheel carries about a quarter of a loaded one (SITE_NOTES): 0.2-0.35
    assert 0.2 < empty.mass_kg / loaded.mass_kg < 0.35


def test_angles_and_shapes(tmp_path):
    path = write(tmp_path, 'vehicles:\n'
                 '  - {type: wagon, axle_flat_lengths_mm: [0, 50, 0, 0],\n'
                 '     axle_flat_angles_deg: [0, 90, 180, 270], flat_shape: rounded}\n'
                 '  - {type: wagon, axle_flat_lengths_mm: [0, 50, 0, 0],\n'
                 '     flat_shape: [chord, rounded, chord, chord]}\n')
    first, second = schema.read_consist(path).vehicles
    assert first.axle_flat_angles_deg == (0.0, 90.0, 180.0, 270.0)
    assert first.flat_shapes == ('rounded',) * 4
    assert second.axle_flat_angles_deg is None
    assert second.flat_shapes == ('chord', 'rounded', 'chord', 'chord')


def test_the_consist_is_immutable(tmp_path):
    consist = schema.read_consist(write(tmp_path, f'vehicles: [{{type: wagon, {SOUND}}}]\n'))
    with pytest.raises(dataclasses.FrozenInstanceError):
        consist.vehicles[0].load = 'empty'
    assert isinstance(consist.vehicles, tuple)
    assert isinstance(consist.vehicles[0].axle_positions_m, tuple)


@pytest.mark.parametrize('path', TRAINS, ids=os.path.basename)
def test_every_shipped_example_loads(path):
    consist = schema.read_consist(path)
    positions = consist.axle_positions_m
    assert all(b > a for a, b in zip(positions, positions[1:]))
    assert consist.axle_count == 4 * len(consist.vehicles)


def test_the_shipped_examples():
    names = {os.path.basename(p): schema.read_consist(p) for p in TRAINS}
    assert set(names) == {'mixed_freight.yaml', 'unit_train_loaded.yaml',
                          'unit_train_empty.yaml', 'short_loaded.yaml', 'short_mixed.yaml'}
    mixed = names['mixed_freight.yaml']
    assert len(mixed.vehicles) == 5 and 'empty' in {v.load for v in mixed.vehicles}
    assert {v.load for v in mixed.vehicles} == {'loaded', 'empty'}
    for name, load in (('unit_train_loaded.yaml', 'loaded'), ('unit_train_empty.yaml', 'empty')):
        assert [v.load for v in names[name].vehicles] == [load] * 20


# -- bad input ------------------------------------------------------------------

SECRET = 'zq7secretvalue'


@pytest.mark.parametrize('text, line, words', [
    (f'vehicles:\n  - {{type: {SECRET}, {SOUND}}}\n', 2, 'type: allowed wagon'),
    (f'vehicles:\n  - {{type: locomotive, {SOUND}}}\n', 2, 'locomotive is not modelled'),
    ('vehicles:\n  - {type: wagon,\n     axle_flat_lengths_mm: [0, 0, 0]}\n', 3,
     'allowed a list of 4 entries'),
    ('vehicles:\n  - {type: wagon, axle_flat_lengths_mm: [0, -5, 0, 0]}\n', 2,
     'out of range'),
    ('vehicles:\n  - {type: wagon, axle_flat_lengths_mm: [0, .nan, 0, 0]}\n', 2,
     'not finite'),
    ('vehicles:\n  - {type: wagon, axle_flat_lengths_mm: [0, .inf, 0, 0]}\n', 2,
     'not finite'),
    (f'vehicles:\n  - {{type: wagon, axle_flat_lengths_mm: [0, {SECRET}, 0, 0]}}\n', 2,
     'not a number'),
    ('vehicle_types:\n  wagon: {length_over_couplers_m: -13.92}\n'
     f'vehicles:\n  - {{type: wagon, {SOUND}}}\n', 2, 'out of range'),
    ('vehicle_types:\n  wagon: {length_over_couplers_m: 9.0}\n'
     f'vehicles:\n  - {{type: wagon, {SOUND}}}\n', 2, 'at least bogie_centre_distance_m'),
    (f'vehicles:\n  - {{type: wagon, count: 0, {SOUND}}}\n', 2, 'count: allowed an integer'),
    (f'vehicles:\n  - {{type: wagon, count: 2.5, {SOUND}}}\n', 2, 'not an integer'),
    (f'vehicles:\n  - {{type: wagon, count: true, {SOUND}}}\n', 2, 'not a number'),
    (f'vehicles:\n  - {{type: wagon, load: {SECRET}, {SOUND}}}\n', 2,
     'load: allowed loaded, empty'),
    (f'vehicles:\n  - {{type: wagon, load: empty, car_body_mass_kg: 9, {SOUND}}}\n', 2,
     'not both'),
    (f'vehicles:\n  - {{type: wagon, flat_shape: {SECRET}, {SOUND}}}\n', 2,
     'flat_shape: allowed one of chord, rounded'),
    ('vehicles:\n  - {type: wagon}\n', 2, 'needs axle_flat_lengths_mm'),
    (f'vehicles:\n  - {{{SOUND}}}\n', 2, 'needs a type'),
    ('vehicles: []\n', 1, 'non-empty list'),
    ('# a train\nvehicles:\n', 2, 'non-empty list'),
    ('- {type: wagon}\n', 1, 'the file must be a mapping'),
    (f'vehicles:\n  - {{type: wagon, type: wagon, {SOUND}}}\n', 2, 'given twice'),
    (f'vehicles:\n  - {{type: wagon, count: 401, {SOUND}}}\n', 2, 'count: allowed'),
    (f'vehicles:\n  - {{type: wagon, count: 400, {SOUND}}}\n'
     f'  - {{type: wagon, {SOUND}}}\n', 3, 'more than 400 vehicles'),
])
def test_bad_files_name_the_line_and_what_is_allowed(tmp_path, text, line, words):
    message = error_of(write(tmp_path, text))
    assert f' line {line}: ' in message, message
    assert words in message, message
    assert SECRET not in message


def test_an_unknown_key_suggests_the_nearest(tmp_path):
    message = error_of(write(tmp_path, 'vehicles:\n  - type: wagon\n'
                             f'    lod: empty\n    {SOUND}\n'))
    assert "line 3: a vehicle: unknown key 'lod' (did you mean load?)" in message
    message = error_of(write(tmp_path, f'vehicle:\n  - {{type: wagon, {SOUND}}}\n'))
    assert "line 1: the file: unknown key 'vehicle' (did you mean vehicles?)" in message
    message = error_of(write(tmp_path, 'vehicles:\n'
                             f'  - {{type: wagon, {SECRET}: 1, {SOUND}}}\n'))
    assert f"unknown key '{SECRET}'; allowed type, count" in message
    # a key that is not a plain name is not quoted
    odd = 'x' * 60
    message = error_of(write(tmp_path, f'vehicles:\n  - {{type: wagon, {odd}: 1, {SOUND}}}\n'))
    assert odd not in message and 'a key that is not one of type' in message


def test_not_yaml_names_the_line(tmp_path):
    message = error_of(write(tmp_path, f'vehicles:\n  - {{type: wagon, {SOUND}\n'
                             f'  - [{SECRET}\n'))
    assert 'not valid YAML' in message and ' line ' in message and SECRET not in message
    message = error_of(write(tmp_path, 'vehicles: a\n---\nvehicles: b\n'))
    assert 'line 2: not valid YAML' in message


@pytest.mark.parametrize('text', ['', '# only a comment\n\n'])
def test_an_empty_file(tmp_path, text):
    assert 'empty (nothing or only comments)' in error_of(write(tmp_path, text))


def test_unreadable_files(tmp_path):
    assert 'No such file' in error_of(str(tmp_path / 'missing.yaml'))
    assert 'not a regular file' in error_of(str(tmp_path))
    path = tmp_path / 'latin1.yaml'
    path.write_bytes(b'vehicles:\n  - {type: w\xe4gon}\n')
    assert 'line 2: not UTF-8 text' in error_of(str(path))
