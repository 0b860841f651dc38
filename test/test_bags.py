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

"""Offline bags: ``wheelflat-sim record``, ``bags.read``, ``bag-info``, bad input.

One short recording (three passages of 13 ms with random flat angles, the
node's defaults otherwise) is read back with the ``mcap`` readers and with
rosbags, and compared with ``Simulation.run`` of the same passages.
"""

import os
import pathlib

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores
from bag_scenario import (BAG_TYPES, bag_counts, PASSAGES, SAMPLE_NS, SAMPLE_TOPIC_COUNT,
                          scenario_fixtures, SETTINGS, STATUS_TYPES)
from harness import refused
from wheelflat_ros import bags, schema
from wheelflat_ros.commands.common import resolve_params
from wheelflat_ros.commands.main import main
from wheelflat_ros.topics import catalogue
from wheelflat_ros.topics.cdr import _template, BulkCdr, typestore
from wheelflat_ros.topics.fields import constant_fields
import yaml

FRAMES = {'/wheel/contact_force': 'wheel_contact', '/axlebox/imu': 'axlebox',
          '/track/sleepers': 'track', '/wheel/state': 'track', '/track/shear_bridges': 'track',
          '/track/rail_accel_1': 'rail_accel_1', '/track/rail_accel_2': 'rail_accel_2'}


params, bag, reference = scenario_fixtures(main, resolve_params, 'bags', 'site', 'run1')


@pytest.fixture(scope='module')
def data(bag):
    return bags.read(bag)


def expected_counts(reference):
    """Return the samples and /clock ticks of the continuous step grid of the passages."""
    steps = sum(r.steps for r in reference)
    return steps // 10, steps // 100      # k = 10, clock every 100 steps (5 ms)


def test_bag_directory(bag):
    names = sorted(os.listdir(bag))
    assert names == sorted(['metadata.yaml', 'params.yaml', 'run1.mcap'])
    siblings = os.listdir(os.path.dirname(bag))
    assert siblings == ['run1']           # no temporary directory left behind


def test_params_yaml_is_the_run(bag, params):
    loaded = schema.load_params_file(str(bag / 'params.yaml'))
    assert schema.resolve(loaded) == params


def test_metadata_for_jazzy(bag, reference):
    """The fields Jazzy's rosbag2_storage reads from metadata.yaml (version 9)."""
    with open(bag / 'metadata.yaml', encoding='utf-8') as stream:
        meta = yaml.safe_load(stream)['rosbag2_bagfile_information']
    assert meta['version'] == 9
    assert meta['storage_identifier'] == 'mcap'
    assert meta['relative_file_paths'] == ['run1.mcap']
    assert meta['compression_format'] == '' and meta['compression_mode'] == ''
    assert isinstance(meta['custom_data'], dict)          # a map, as rosbag2 decodes it
    assert isinstance(meta['ros_distro'], str)
    samples, ticks = expected_counts(reference)
    total = SAMPLE_TOPIC_COUNT * samples + ticks + len(STATUS_TYPES) * PASSAGES
    assert meta['message_count'] == total
    assert meta['starting_time']['nanoseconds_since_epoch'] == SAMPLE_NS
    assert meta['duration']['nanoseconds'] == (samples - 1) * SAMPLE_NS
    assert [f['path'] for f in meta['files']] == ['run1.mcap']
    assert meta['files'][0]['message_count'] == total
    topics = {t['topic_metadata']['name']: t for t in meta['topics_with_message_count']}
    assert set(topics) == set(BAG_TYPES)
    # the node's QoS: the report's keeps the last for late joiners, /diagnostics 10
    offered = {'/site/passage_report': (1, 'transient_local'), '/diagnostics': (10, 'volatile')}
    for name, entry in topics.items():
        topic = entry['topic_metadata']
        assert topic['type'] == BAG_TYPES[name]
        assert topic['serialization_format'] == 'cdr'
        assert topic['type_description_hash'].startswith('RIHS01_')
        assert entry['message_count'] == bag_counts(samples, ticks)[name]
        (qos,) = topic['offered_qos_profiles']            # a list in version 9
        assert qos['history'] == 'keep_last' and qos['reliability'] == 'reliable'
        assert (qos['depth'], qos['durability']) == offered.get(name, (1000, 'volatile'))
        for key in ('deadline', 'lifespan', 'liveliness_lease_duration'):
            assert set(qos[key]) == {'sec', 'nsec'}
        assert qos['liveliness'] == 'automatic'
        assert qos['avoid_ros_namespace_conventions'] is False


def test_read_with_mcap(bag, reference):
    """The independent MCAP readers decode every message with the bag's own schemas."""
    samples, ticks = expected_counts(reference)
    counts = {}
    stamps = {}
    with open(bag / 'run1.mcap', 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        channels = {c.topic: c for c in summary.channels.values()}
        assert set(channels) == set(BAG_TYPES)
        for topic, channel in channels.items():
            assert channel.message_encoding == 'cdr'
            assert summary.schemas[channel.schema_id].name == BAG_TYPES[topic]
            assert summary.schemas[channel.schema_id].encoding == 'ros2msg'
        for schema_, channel, message, decoded in reader.iter_decoded_messages():
            topic = channel.topic
            counts[topic] = counts.get(topic, 0) + 1
            time = decoded.clock if topic == '/clock' else decoded.header.stamp
            ns = time.sec * 1_000_000_000 + time.nanosec
            assert message.log_time == ns                 # receive time = stamp
            stamps.setdefault(topic, []).append(ns)
            if topic in FRAMES:
                assert decoded.header.frame_id == FRAMES[topic]
            if topic == '/track/sleepers':
                assert list(decoded.name) == [f'sleeper_{j}' for j in range(27, 37)]
                assert len(decoded.effort) == 10
            if topic == '/track/shear_bridges':
                assert list(decoded.name) == [f'crib_{k}' for k in range(26, 37)]
                assert len(decoded.effort) == 11
    assert counts == bag_counts(samples, ticks)
    grid = SAMPLE_NS * np.arange(1, samples + 1)
    for topic in FRAMES:
        np.testing.assert_array_equal(stamps[topic], grid)
    np.testing.assert_array_equal(stamps['/clock'], 10 * SAMPLE_NS * np.arange(1, ticks + 1))


def test_read_with_rosbags(bag, reference):
    samples, ticks = expected_counts(reference)
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        found = {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}
        counts = bag_counts(samples, ticks)
        assert found == {t: (BAG_TYPES[t], counts[t]) for t in BAG_TYPES}
        last = {}
        for connection, ns, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            time = msg.clock if connection.topic == '/clock' else msg.header.stamp
            assert ns == time.sec * 1_000_000_000 + time.nanosec
            assert ns > last.get(connection.topic, -1)
            last[connection.topic] = ns


def test_values_equal_the_offline_run(data, reference, params):
    """Every sample equals ``Simulation.run``'s record at that instant (same passage)."""
    dt = params['time_step_s']
    state = data['/wheel/state']
    index = state['passage_index'].astype(int)
    assert sorted(set(index)) == list(range(PASSAGES))
    angles = []
    start_ns = 0
    first_step = 1
    for p, result in enumerate(reference):
        rows = np.nonzero(index == p)[0]
        rec = result.record
        t = state['passage_time'][rows]
        at = np.rint(t / dt).astype(int) - 1                 # the record's row of each sample
        assert np.all((first_step + at) % 10 == 0)           # the node's sampling rule
        np.testing.assert_array_equal(data['/wheel/state']['stamp_ns'][rows],
                                      start_ns + np.rint(rec.t[at] * 1e9).astype(np.int64))
        contact = data['/wheel/contact_force']
        np.testing.assert_array_equal(contact['force'][rows, 2], rec.contact_force[at])
        np.testing.assert_array_equal(contact['force'][rows, 0], rec.friction_force[at])
        np.testing.assert_array_equal(contact['torque'][rows, 1], rec.friction_torque[at])
        imu = data['/axlebox/imu']
        np.testing.assert_array_equal(imu['linear_acceleration'][rows, 2],
                                      rec.vehicle_acceleration[at, 1] + params['gravity_mps2'])
        sleepers = data['/track/sleepers']
        cols = [j - 1 for j in params['instrumented_sleepers']]
        np.testing.assert_array_equal(sleepers['effort'][rows], rec.pad_force[at][:, cols])
        np.testing.assert_array_equal(sleepers['position'][rows],
                                      rec.sleeper_displacement[at][:, cols])
        np.testing.assert_array_equal(data['/track/shear_bridges']['effort'][rows],
                                      rec.rail_shear_force[at])
        for k in (1, 2):
            np.testing.assert_array_equal(
                data[f'/track/rail_accel_{k}']['linear_acceleration'][rows, 2],
                rec.rail_acceleration[at, k - 1] + params['gravity_mps2'])
        np.testing.assert_array_equal(state['wheel_position'][rows], rec.wheel_position[at])
        np.testing.assert_array_equal(state['flat_angle'][rows], rec.flat_angle[at])
        entry = state['flat_entry_angle'][rows]
        assert np.all(entry == entry[0])
        angles.append(entry[0])
        start_ns += int(round(rec.t[-1] * 1e9))
        first_step += result.steps
    assert len(set(angles)) == PASSAGES                      # drawn, not fixed


def test_read_fields(data):
    assert set(data) == set(BAG_TYPES)
    for topic, fields in data.items():
        np.testing.assert_array_equal(fields['receive_ns'], fields['stamp_ns'])
    assert data['/track/sleepers']['names'] == tuple(f'sleeper_{j}' for j in range(27, 37))
    assert data['/wheel/state']['names'] == catalogue.WHEEL_STATE_NAMES
    assert data['/axlebox/imu']['frame_id'] == 'axlebox'


def test_read_some_topics(bag):
    some = bags.read(bag, ['wheel/contact_force', '/clock'])
    assert set(some) == {'/wheel/contact_force', '/clock'}


def test_read_refuses(bag, tmp_path):
    with pytest.raises(bags.BagError, match='not in the bag'):
        bags.read(bag, ['/no/such/topic'])
    with pytest.raises(bags.BagError, match='not a rosbag2 bag'):
        bags.read(tmp_path)


def test_bulk_cdr_is_rosbags_serialisation(data):
    """The bulk bytes of a message are rosbags' own serialisation of it."""
    store = typestore()
    constants = constant_fields(catalogue.TopicSet(instrumented=(27, 28, 29)))
    widths = {'position': 3, 'velocity': 3, 'effort': 3}
    template = _template(store, catalogue.TOPIC_TYPES[catalogue.TOPIC_SLEEPERS],
                         constants[catalogue.TOPIC_SLEEPERS], widths)
    bulk = BulkCdr(store, template, 'header.stamp', widths)
    rng = np.random.default_rng(1)
    fields = {name: rng.normal(size=(5, 3)) for name in widths}
    stamps = [1, 999_999_999, 1_000_000_000, 12_345_678_901, 2 ** 40]
    raw = bulk.pack(stamps, fields)
    for i, ns in enumerate(stamps):
        msg = template
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
        for name in widths:
            setattr(msg, name, fields[name][i])
        assert raw[i].tobytes() == bytes(store.serialize_cdr(msg, msg.__msgtype__))


def test_sqlite3_storage(tmp_path, capsys):
    out = tmp_path / 'db'
    assert main(['record', '--out', str(out), '--quiet', '--duration', '0.003',
                 '--storage', 'sqlite3']) == 0
    assert sorted(os.listdir(out)) == ['db.db3', 'metadata.yaml', 'params.yaml']
    got = bags.read(out)
    np.testing.assert_array_equal(got['/wheel/state']['stamp_ns'],
                                  SAMPLE_NS * np.arange(1, 7))
    assert main(['bag-info', str(out)]) == 0
    text = capsys.readouterr().out
    assert 'sqlite3' in text and 'Count: 6' in text


def test_a_compressed_bag_holds_the_same_messages(tmp_path, capsys):
    """--compress: zstd MCAP chunks, read back (by rosbags and by mcap) as the plain bag."""
    args = ['record', '--quiet', '--duration', '0.02']
    assert main(args + ['--out', str(tmp_path / 'plain')]) == 0
    assert main(args + ['--out', str(tmp_path / 'zstd'), '--compress']) == 0
    plain, packed = bags.read(tmp_path / 'plain'), bags.read(tmp_path / 'zstd')
    assert plain.keys() == packed.keys()
    for topic in plain:
        for name in plain[topic]:
            np.testing.assert_array_equal(np.asarray(packed[topic][name]),
                                          np.asarray(plain[topic][name]), err_msg=topic)
    with open(next((tmp_path / 'zstd').glob('*.mcap')), 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        chunks = {c.compression for c in reader.get_summary().chunk_indexes}
        count = sum(1 for _ in reader.iter_decoded_messages())
    assert chunks == {'zstd'} and count == sum(
        len(columns['stamp_ns']) for columns in plain.values() if 'stamp_ns' in columns)
    assert main(args + ['--out', str(tmp_path / 'db'), '--compress', '--storage',
                        'sqlite3']) == 2
    assert '--compress' in capsys.readouterr().err and not (tmp_path / 'db').exists()


def test_bag_info(bag, capsys, reference):
    samples, ticks = expected_counts(reference)
    assert main(['bag-info', str(bag)]) == 0
    text = capsys.readouterr().out
    assert 'Storage id:         mcap' in text
    total = SAMPLE_TOPIC_COUNT * samples + ticks + len(STATUS_TYPES) * PASSAGES
    assert f'Messages:           {total}' in text
    assert (f'Topic: /wheel/contact_force | Type: geometry_msgs/msg/WrenchStamped | '
            f'Count: {samples} | Serialization Format: cdr') in text


def test_duration_runs_passages_one_after_another(tmp_path, reference):
    out = tmp_path / 'long'
    span = sum(r.steps for r in reference[:2]) + 40       # into the third passage
    assert main(['record', '--out', str(out), '--quiet', '--duration', f'{span * 5e-5:.6f}']
                + sum((['--set', s] for s in SETTINGS), [])) == 0
    state = bags.read(out, ['/wheel/state'])['/wheel/state']
    assert sorted(set(state['passage_index'].astype(int))) == [0, 1, 2]
    np.testing.assert_array_equal(state['stamp_ns'], SAMPLE_NS * np.arange(1, span // 10 + 1))


def _refused(capsys, argv, named):
    refused(capsys, main(argv), named)


def test_existing_non_empty_out_needs_force(tmp_path, capsys):
    out = tmp_path / 'full'
    assert main(['record', '--out', str(out), '--quiet', '--duration', '0.002']) == 0
    before = {name: (out / name).read_bytes() for name in os.listdir(out)}
    capsys.readouterr()
    _refused(capsys, ['record', '--out', str(out), '--duration', '0.002'], '--force')
    assert {name: (out / name).read_bytes() for name in os.listdir(out)} == before
    assert main(['record', '--out', str(out), '--quiet', '--duration', '0.004',
                 '--force']) == 0
    assert sorted(os.listdir(out)) == ['full.mcap', 'metadata.yaml', 'params.yaml']
    assert (out / 'full.mcap').read_bytes() != before['full.mcap']
    assert sorted(os.listdir(tmp_path)) == ['full']


def _tree(folder):
    return sorted(str(p.relative_to(folder)) for p in folder.rglob('*'))


@pytest.mark.parametrize('where', ['not a bag', 'the working directory', 'a parent of it',
                                   'HOME'])
def test_force_replaces_a_bag_only(tmp_path, capsys, monkeypatch, where):
    """--force deletes no directory but a bag, never the working directory or its parents."""
    top = tmp_path / 'top'
    here = top / 'work'
    here.mkdir(parents=True)
    (here / 'metadata.yaml').write_text('a bag, say')     # even a bag: it is where we are
    (here / 'notes.txt').write_text('mine')
    (top / 'other.txt').write_text('mine too')
    monkeypatch.chdir(here)
    out, named = {
        'not a bag': (tmp_path / 'plain', 'holds no metadata.yaml'),
        'the working directory': (pathlib.Path('.'), 'working directory'),
        'a parent of it': (pathlib.Path('..'), 'working directory'),
        'HOME': (tmp_path / 'home', 'never replaces'),
    }[where]
    if where == 'not a bag':
        out.mkdir()
        (out / 'results.csv').write_text('1,2\n')
    if where == 'HOME':
        out.mkdir()
        (out / 'metadata.yaml').write_text('looks like a bag')
        monkeypatch.setenv('HOME', str(out))
    before = _tree(tmp_path)
    _refused(capsys, ['record', '--out', str(out), '--quiet', '--duration', '0.002',
                      '--force'], named)
    assert _tree(tmp_path) == before


def test_out_as_a_link_to_a_directory_is_followed(tmp_path):
    """A link to a directory is followed by record as by run, sweep and plot; --force too."""
    target = tmp_path / 'target'
    target.mkdir()
    link = tmp_path / 'link'
    link.symlink_to(target)
    assert main(['record', '--out', str(link), '--quiet', '--duration', '0.002']) == 0
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert sorted(os.listdir(target)) == ['metadata.yaml', 'params.yaml', 'target.mcap']
    first = (target / 'target.mcap').read_bytes()
    assert main(['record', '--out', str(link), '--quiet', '--duration', '0.004',
                 '--force']) == 0
    assert link.is_symlink() and (target / 'target.mcap').read_bytes() != first
    assert sorted(os.listdir(tmp_path)) == ['link', 'target']
    assert bags.read(link, ['/wheel/state'])['/wheel/state']['stamp_ns'].size == 8


def test_empty_out_is_used(tmp_path):
    out = tmp_path / 'empty'
    out.mkdir()
    assert main(['record', '--out', str(out), '--quiet', '--duration', '0.002']) == 0
    assert 'metadata.yaml' in os.listdir(out)


@pytest.mark.parametrize('extra, named', [
    (['--storage', 'rosbag'], '--storage'),
    (['--passages', '0'], '--passages'),
    (['--passages', 'two'], '--passages'),
    (['--passages', '2', '--duration', '1'], '--duration'),
    (['--duration', '-1'], '--duration'),
    (['--set', 'speed_kmh=fast'], 'speed_kmh'),
    (['--params', '/no/such/file.yaml'], '/no/such/file.yaml'),
])
def test_bad_input(capsys, tmp_path, extra, named):
    out = tmp_path / 'never'
    _refused(capsys, ['record', '--out', str(out)] + extra, named)
    assert not out.exists()
    assert os.listdir(tmp_path) == []


def test_out_is_a_file(capsys, tmp_path):
    out = tmp_path / 'file'
    out.write_text('x')
    _refused(capsys, ['record', '--out', str(out), '--duration', '0.002'], '--out')
    assert out.read_text() == 'x'


def test_bag_info_refuses_what_is_no_bag(capsys, tmp_path):
    _refused(capsys, ['bag-info', str(tmp_path)], 'not a rosbag2 bag')
    (tmp_path / 'metadata.yaml').write_text('rosbag2_bagfile_information: {version: 9}\n')
    _refused(capsys, ['bag-info', str(tmp_path)], str(tmp_path))


def test_bulk_read_equals_message_by_message(bag):
    """The bulk decoder of ``read`` gives what rosbags' deserialisation of each message gives."""
    from wheelflat_ros.bags.reader import _bulk_columns, _columns
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for connection in reader.connections:
            if connection.topic in STATUS_TYPES:      # DiagnosticArray: message by message
                continue
            raws = [bytes(raw) for _, _, raw in reader.messages(connections=[connection])]
            bulk = _bulk_columns(reader.typestore, connection.msgtype, raws)
            assert bulk is not None, connection.topic
            each = _columns(connection.msgtype,
                            [reader.deserialize(r, connection.msgtype) for r in raws])
            assert set(bulk) == set(each)
            for key, value in each.items():
                if isinstance(value, np.ndarray):
                    np.testing.assert_array_equal(bulk[key], value)
                    assert bulk[key].shape == value.shape
                else:
                    assert bulk[key] == value


def test_bulk_read_refuses_another_layout():
    """Messages whose constant fields differ (here the frame_id) are decoded one by one."""
    from wheelflat_ros.bags.reader import _bulk_columns
    store = typestore()
    t = store.types
    raws = []
    for frame in ('aaaa', 'bbbb'):
        msg = t['sensor_msgs/msg/Imu'](
            header=t['std_msgs/msg/Header'](stamp=t['builtin_interfaces/msg/Time'](
                sec=1, nanosec=2), frame_id=frame),
            orientation=t['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0),
            orientation_covariance=np.zeros(9),
            angular_velocity=t['geometry_msgs/msg/Vector3'](x=0.0, y=1.0, z=0.0),
            angular_velocity_covariance=np.zeros(9),
            linear_acceleration=t['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=9.81),
            linear_acceleration_covariance=np.zeros(9))
        raws.append(bytes(store.serialize_cdr(msg, msg.__msgtype__)))
    assert _bulk_columns(store, 'sensor_msgs/msg/Imu', raws[:1]) is not None
    assert _bulk_columns(store, 'sensor_msgs/msg/Imu', raws) is None
