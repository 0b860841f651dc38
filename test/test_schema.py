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

"""Tests of the one parameter schema, the package wheelflat_ros.schema."""

import math
import os

import pytest
from wheelflat_ros import schema
from wheelflat_ros.schema import ParameterError
import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PARAMS_YAML = os.path.join(ROOT, 'config', 'params.yaml')
PARAMETERS_MD = os.path.join(ROOT, 'docs', 'PARAMETERS.md')
BEGIN = '<!-- params:begin -->'
END = '<!-- params:end -->'


def error_of(overrides):
    """Return the message of the ParameterError that resolve() raises."""
    with pytest.raises(ParameterError) as info:
        schema.resolve(overrides)
    message = str(info.value)
    assert '\n' not in message, f'message is not one line: {message!r}'
    return message


# -- single values -----------------------------------------------------------

def test_unknown_name():
    message = error_of({'speed_kph': 100.0})
    assert "'speed_kph'" in message and 'unknown parameter' in message


def test_an_unknown_name_suggests_the_nearest():
    message = error_of({'flat_lenght_mm': 100.0})
    assert "unknown parameter 'flat_lenght_mm' (did you mean flat_length_mm?)" in message
    # nothing near: no suggestion
    assert 'did you mean' not in error_of({'zzzzqqq': 1.0})


def test_unknown_name_in_assignment():
    with pytest.raises(ParameterError, match="unknown parameter 'nope'"):
        schema.parse_assignment('nope=1')
    with pytest.raises(ParameterError, match='expected name=value'):
        schema.parse_assignment('speed_kmh')


@pytest.mark.parametrize('name, value', [
    ('speed_kmh', 400.0),
    ('speed_kmh', 0.5),          # below the slowest passage
    ('rounded_flat_length_mm', 0.0),     # exclusive minimum
    ('speed_kmh', -1.0),
    ('flat_length_mm', 401.0),
    ('n_sleepers', 2),
    ('contact_points', 20002),
    ('time_step_s', 1e-3),
    ('wheel_poisson_ratio', 0.5),
    ('instrumented_sleepers', [0, 5]),
])
def test_out_of_range(name, value):
    message = error_of({name: value})
    param = schema.lookup(name)
    assert f"parameter '{name}'" in message
    assert f'allowed {param.allowed()}' in message


@pytest.mark.parametrize('name, value', [
    ('speed_kmh', 'fast'),
    ('speed_kmh', None),
    ('speed_kmh', True),         # a bool is not a number
    ('speed_kmh', [100.0]),
    ('n_sleepers', 41.5),
    ('n_sleepers', '41.0'),
    ('n_sleepers', 'many'),
    ('contact_model', 'winkler'),
    ('contact_model', 3),
    ('publish_clock', 1),
    ('publish_clock', 'yes'),
    ('voided_sleepers', 'a,b'),
    ('voided_sleepers', 7),
])
def test_wrong_type(name, value):
    message = error_of({name: value})
    assert f"parameter '{name}'" in message
    assert f'allowed {schema.lookup(name).allowed()}' in message


@pytest.mark.parametrize('name', ['speed_kmh', 'flat_length_mm', 'wheel_radius_m'])
@pytest.mark.parametrize('value', [math.nan, 'nan', math.inf, -math.inf, 'inf'])
def test_not_finite(name, value):
    message = error_of({name: value})
    assert f"parameter '{name}'" in message
    assert 'finite' in message and 'allowed' in message


def test_nan_for_an_integer():
    message = error_of({'n_sleepers': math.nan})
    assert "parameter 'n_sleepers'" in message and 'allowed an integer' in message


def test_repeated_list_entries():
    message = error_of({'voided_sleepers': [3, 3]})
    assert "parameter 'voided_sleepers'" in message


# -- combinations ------------------------------------------------------------

def test_flat_too_long_for_the_wheel():
    message = error_of({'wheel_radius_m': 0.3, 'flat_length_mm': 350.0})
    assert "parameter 'flat_length_mm'" in message
    assert 'shorter than 300 mm' in message


def test_flat_limit_is_a_60_degree_chord():
    radius = 0.3
    limit_mm = 2e3 * radius * math.sin(math.radians(30.0))
    schema.resolve({'wheel_radius_m': radius, 'flat_length_mm': limit_mm - 1.0})
    error_of({'wheel_radius_m': radius, 'flat_length_mm': limit_mm})


@pytest.mark.parametrize('name, value', [
    ('start_position_m', 0.0),
    ('start_position_m', 30.0),
    ('end_position_m', 0.01),
    ('end_position_m', 100.0),
])
def test_position_off_the_track(name, value):
    overrides = {name: value}
    if name == 'start_position_m' and value > 20:
        overrides['end_position_m'] = value + 1.0
    message = error_of(overrides)
    assert f"parameter '{name}'" in message
    assert 'allowed [0.08, 21.66] m' in message


def test_track_length_follows_the_sleepers():
    message = error_of({'n_sleepers': 21, 'end_position_m': 20.0})
    assert "parameter 'end_position_m'" in message
    assert 'allowed [0.08, 10.79] m' in message


def test_end_before_start():
    message = error_of({'start_position_m': 10.0, 'end_position_m': 9.0})
    assert "parameter 'end_position_m'" in message and 'start_position_m' in message


def test_sample_rate_above_one_over_dt():
    message = error_of({'time_step_s': 1e-4, 'sample_rate_hz': 20000.0})
    assert "parameter 'sample_rate_hz'" in message
    assert 'at most 1/time_step_s = 10000 Hz' in message
    # Exactly 1/dt is allowed.
    assert schema.resolve({'time_step_s': 1e-4, 'sample_rate_hz': 1e4})['sample_rate_hz'] == 1e4


def test_too_few_contact_points():
    message = error_of({'contact_points': 101})
    assert "parameter 'contact_points'" in message
    assert 'at least 321 points' in message


def test_few_contact_points_are_fine_for_hertz():
    values = schema.resolve({'contact_model': 'hertz', 'contact_points': 3})
    assert values['contact_points'] == 3


@pytest.mark.parametrize('name', ['voided_sleepers', 'instrumented_sleepers'])
def test_sleeper_that_does_not_exist(name):
    message = error_of({name: [2, 42]})
    assert f"parameter '{name}'" in message and 'allowed 1..41' in message


# -- valid values ------------------------------------------------------------

@pytest.mark.parametrize('name, given, expected', [
    ('speed_kmh', '120', 120.0),
    ('speed_kmh', 80, 80.0),
    ('flat_length_mm', ' 50.5 ', 50.5),
    ('n_sleepers', '41', 41),
    ('n_sleepers', 41.0, 41),
    ('contact_points', 2001, 2001),
    ('publish_clock', 'false', False),
    ('publish_clock', 'True', True),
    ('publish_clock', False, False),
    ('contact_model', 'hertz', 'hertz'),
    ('voided_sleepers', '[12, 10,11]', [10, 11, 12]),
    ('voided_sleepers', '', []),
    ('instrumented_sleepers', (30, 28), [28, 30]),
])
def test_valid_values_convert(name, given, expected):
    value = schema.lookup(name).validate(given)
    assert value == expected
    assert type(value) is type(expected)


def test_parse_assignment_converts():
    assert schema.parse_assignment('speed_kmh = 60') == ('speed_kmh', 60.0)
    assert schema.parse_assignment('voided_sleepers=1,2') == ('voided_sleepers', [1, 2])


def test_resolve_keeps_base_and_reports_changes():
    base = schema.resolve({})
    new = schema.resolve({'speed_kmh': 60}, base=base)
    assert new['speed_kmh'] == 60.0
    assert schema.changed(base, new) == ['speed_kmh']
    assert base['speed_kmh'] == 100.0


def test_every_default_passes_its_own_validation():
    for param in schema.PARAMETERS:
        assert param.validate(param.default) == param.default, param.name
    schema.check_consistency(schema.defaults())
    assert schema.resolve({}) == schema.defaults()


def test_defaults_are_fresh_copies():
    first = schema.defaults()
    first['instrumented_sleepers'].append(40)
    assert 40 not in schema.defaults()['instrumented_sleepers']


def test_names_are_unique_and_described():
    names = [p.name for p in schema.PARAMETERS]
    assert len(names) == len(set(names))
    for param in schema.PARAMETERS:
        assert param.description.strip(), param.name
        assert param.type in ('float', 'int', 'bool', 'str', 'path', 'address', 'int_list',
                              'float_list'), param.name


@pytest.mark.parametrize('value, ok', [
    ('', True), ('tcp://127.0.0.1:8786', True), ('scheduler.site:8786', True),
    ('[::1]:8786', True), ('tls://a.b:1', True), ('8786', False), ('http://a:1', False),
    ('a b:1', False), ('a:', False), ('tcp://:1', False)])
def test_a_scheduler_address_is_host_and_port(value, ok):
    """dask_scheduler_address: [tcp:// or tls://]host:port or nothing, else one line."""
    if ok:
        assert schema.resolve({'dask_scheduler_address': value})['dask_scheduler_address'] \
            == value
    else:
        with pytest.raises(ParameterError, match="'dask_scheduler_address': allowed a "
                                                 'scheduler address'):
            schema.resolve({'dask_scheduler_address': value})


# -- generated files ---------------------------------------------------------

def test_config_params_yaml_is_generated_from_the_schema():
    with open(PARAMS_YAML, encoding='utf-8') as stream:
        shipped = stream.read()
    assert shipped == schema.to_yaml(project=True), \
        'config/params.yaml is out of date: run `make params`'


def test_parameters_md_table_is_generated_from_the_schema():
    with open(PARAMETERS_MD, encoding='utf-8') as stream:
        text = stream.read()
    assert text.count(BEGIN) == 1 and text.count(END) == 1
    block = text.split(BEGIN, 1)[1].split(END, 1)[0]
    assert block.strip('\n') == schema.to_markdown_table().strip('\n'), \
        'the parameter table of docs/PARAMETERS.md is out of date: run `make params`'


def test_a_users_yaml_has_a_users_head():
    # "Do not edit by hand" is the note of the project's generated file only.
    user = schema.to_yaml()
    assert 'Do not edit' not in user and 'regenerate' not in user
    assert '--params-file' in user
    assert 'Do not edit by hand' in schema.to_yaml(project=True)
    assert yaml.safe_load(user) == yaml.safe_load(schema.to_yaml(project=True))


def test_select_by_name_and_group():
    assert [p.name for p in schema.select(['flat_length_mm', 'speed_kmh'])] == [
        'speed_kmh', 'flat_length_mm']
    wagon = schema.select(group='wagon')
    assert wagon and {p.group for p in wagon} == {'wagon'}
    with pytest.raises(ParameterError, match=r'did you mean speed_kmh\?'):
        schema.select(['sped_kmh'])
    with pytest.raises(ParameterError, match="--group 'wagons': not a group, allowed one "
                                             'of scenario, flat'):
        schema.select(group='wagons')


def test_rail_description():
    smooth = schema.resolve({})
    assert schema.rail_description(smooth) == 'smooth rail'
    rough = schema.resolve({'rail_psd': 'fra4', 'weld_dip_depth_mm': 1.0,
                            'squat_depth_mm': 0.5})
    text = schema.rail_description(rough)
    assert text.startswith('rail_psd=fra4 (1-50 m, seed 1), weld dip 1 mm at '), text
    assert 'squat 0.5 mm' in text


def test_yaml_lists_every_parameter_once():
    data = yaml.safe_load(schema.to_yaml())
    params = data['/**']['ros__parameters']
    assert list(params) == [p.name for p in schema.PARAMETERS]


# -- parameter files ---------------------------------------------------------

def load_error(path):
    with pytest.raises(ParameterError) as info:
        schema.load_params_file(str(path))
    message = str(info.value)
    assert '\n' not in message, f'message is not one line: {message!r}'
    assert str(path) in message
    return message


def test_load_shipped_config():
    raw = schema.load_params_file(PARAMS_YAML)
    assert set(raw) == set(schema.BY_NAME)
    assert schema.resolve(raw) == schema.defaults()


def test_load_flat_mapping(tmp_path):
    path = tmp_path / 'flat.yaml'
    path.write_text('speed_kmh: 80\nflat_length_mm: 50\nvoided_sleepers: [20, 21]\n')
    raw = schema.load_params_file(str(path))
    assert raw == {'speed_kmh': 80, 'flat_length_mm': 50, 'voided_sleepers': [20, 21]}
    values = schema.resolve(raw)
    assert values['speed_kmh'] == 80.0 and values['voided_sleepers'] == [20, 21]


@pytest.mark.parametrize('node_key', ['track_sim', '/track_sim', '/**'])
def test_load_ros_layout(tmp_path, node_key):
    path = tmp_path / 'ros.yaml'
    path.write_text(f"'{node_key}':\n  ros__parameters:\n    speed_kmh: 60.0\n")
    assert schema.load_params_file(str(path)) == {'speed_kmh': 60.0}


def test_load_missing_file(tmp_path):
    message = load_error(tmp_path / 'nowhere.yaml')
    assert 'No such file' in message


def test_load_binary_file(tmp_path):
    path = tmp_path / 'bad.yaml'
    path.write_bytes(b'\xff\xfe\x00speed_kmh: 1\n')
    assert 'not UTF-8 text' in load_error(path)


def test_load_malformed_yaml(tmp_path):
    path = tmp_path / 'bad.yaml'
    path.write_text('speed_kmh: 80\nflat_length_mm: [1, 2\n')
    message = load_error(path)
    assert 'not valid YAML at line' in message


def test_load_not_a_mapping(tmp_path):
    path = tmp_path / 'list.yaml'
    path.write_text('- speed_kmh\n- 80\n')
    assert 'expected a mapping' in load_error(path)


def test_load_unknown_name(tmp_path):
    path = tmp_path / 'unknown.yaml'
    path.write_text('track_sim:\n  ros__parameters:\n    speed_kmh: 80\n    sped_kmh: 80\n')
    assert "unknown parameter 'sped_kmh' (did you mean speed_kmh?)" in load_error(path)


@pytest.mark.parametrize('overrides, words', [
    ({'shear_bridge_cribs': [26, 41]},
     "'shear_bridge_cribs': crib 41 does not exist, allowed 1..40"),
    ({'shear_bridge_cribs': [0]}, "'shear_bridge_cribs': got 0, allowed a list of integers"),
    ({'rail_accelerometer_positions_m': [16.3, 21.8]},
     "'rail_accelerometer_positions_m': got 21.8, allowed [0, 21.74] m (the track)"),
    ({'rail_accelerometer_positions_m': [-1.0]}, "'rail_accelerometer_positions_m': got"),
    ({'sensor_model': 'analog'}, "'sensor_model': got 'analog', allowed one of ideal, daq"),
    ({'load_cell_range_kn': 0.0}, "'load_cell_range_kn': got 0.0, allowed a finite number in (0"),
    ({'daq_adc_bits': 4}, "'daq_adc_bits': got 4, allowed an integer in [8, 32]"),
])
def test_the_sites_parameters_are_checked(overrides, words):
    with pytest.raises(schema.ParameterError) as info:
        schema.resolve(overrides)
    assert words in str(info.value) and '\n' not in str(info.value)
