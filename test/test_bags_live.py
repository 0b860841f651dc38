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

"""Live bags: ``wheelflat-sim record-live`` of the running node, signals, bad input.

One node process (the short passages of test_bags.py, real_time_factor 1:
its publishing rate is capped at real time, 8200 messages/s, which the
recorder keeps up with; at 0 the rate is the solver's, unbounded on a fast
machine) runs for the module, in the root namespace on the DDS domain of this
test process (conftest.py), so that the recorder's default topics are the node's.  It is
recorded three times, by ``record-live`` processes: until SIGINT (default
topics, MCAP; compared byte for byte with the offline ``wheelflat-sim
record`` of the same scenario), until SIGKILL (two named topics, over a
directory replaced with ``--force``), and for ``--duration`` (sqlite3,
``--use-sim-time``).  Times are printed, not asserted.
"""

import contextlib
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

# conftest.py has set this process's own DDS domain (ROS_DOMAIN_ID).

pytest.importorskip('rclpy')

from mcap.reader import make_reader  # noqa: E402
from mcap.stream_reader import StreamReader  # noqa: E402
from mcap_ros2.decoder import DecoderFactory  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402
from rosbags.typesys import get_typestore, Stores  # noqa: E402
from bag_scenario import (PREFIX, record_argv, SAMPLE_NS, SETTINGS,  # noqa: E402
                          STATUS_TYPES, TYPES)
from harness import Process, refused, same_message, wait_for  # noqa: E402
from wheelflat_ros import bags  # noqa: E402
from wheelflat_ros.bags.stamps import cdr_time_ns, stamp_gaps  # noqa: E402
from wheelflat_ros.commands.common import resolve_params  # noqa: E402
from wheelflat_ros.commands.main import main  # noqa: E402
from wheelflat_ros.commands.record_live import FLUSH_S  # noqa: E402
from wheelflat_ros.topics.cdr import typestore  # noqa: E402
import yaml  # noqa: E402

CLOCK_NS = 5_000_000                   # /clock every 5 ms
#: The first start of the node may compile the numba kernels.
START_TIMEOUT_S = 300.0
#: Wall seconds recorded after the first messages are on disk: how long the
#: recording runs (its length, not a wait for something to happen).
RECORD_S = 3.0
#: The site's report, which record-live records by default.
REPORT = '/site/passage_report'
#: Its message type.
STATUS_ARRAY = 'diagnostic_msgs/msg/DiagnosticArray'


# -- the stamp grid ---------------------------------------------------------------

def test_stamp_gaps_of_a_full_grid():
    g = stamp_gaps(SAMPLE_NS * np.arange(1, 101))
    assert g == {'count': 100, 'first_ns': SAMPLE_NS, 'last_ns': 100 * SAMPLE_NS,
                 'period_ns': SAMPLE_NS, 'gaps': 0, 'missing': 0, 'largest_gap_ns': 0,
                 'repeated': 0, 'backwards': 0, 'on_grid': 1.0}


def test_stamp_gaps_counts_drops():
    grid = list(SAMPLE_NS * np.arange(1, 101))
    del grid[10]                        # one drop
    del grid[50:53]                     # three in a row
    g = stamp_gaps(grid)
    assert (g['gaps'], g['missing'], g['largest_gap_ns']) == (2, 4, 4 * SAMPLE_NS)
    assert g['period_ns'] == SAMPLE_NS and g['count'] == 96
    assert g['repeated'] == 0 and g['backwards'] == 0


def test_stamp_gaps_repeated_and_backwards():
    grid = [1, 2, 3, 3, 4, 5, 2, 3, 4, 5, 6]
    g = stamp_gaps(np.array(grid) * SAMPLE_NS)
    assert g['repeated'] == 1 and g['backwards'] == 1
    assert g['period_ns'] == SAMPLE_NS and g['missing'] == 0


def test_stamp_gaps_tells_an_irregular_topic():
    grid = SAMPLE_NS * np.arange(1, 101)
    assert stamp_gaps(np.delete(grid, [5, 30, 31]))['on_grid'] == 1.0   # drops stay on it
    jitter = grid + np.random.default_rng(3).integers(-SAMPLE_NS // 3, SAMPLE_NS // 3, 100)
    assert stamp_gaps(jitter)['on_grid'] < 0.5


def test_stamp_gaps_of_few_stamps():
    assert stamp_gaps([])['period_ns'] is None
    assert stamp_gaps([7])['count'] == 1
    assert stamp_gaps([7, 7])['repeated'] == 1


def test_cdr_time_is_rosbags_serialisation():
    store = typestore()
    t = store.types
    for ns in (0, 1, 999_999_999, 12_345_678_901):
        sec, nanosec = divmod(ns, 1_000_000_000)
        msg = t['rosgraph_msgs/msg/Clock'](clock=t['builtin_interfaces/msg/Time'](
            sec=sec, nanosec=nanosec))
        assert cdr_time_ns(bytes(store.serialize_cdr(msg, msg.__msgtype__))) == ns
        big = bytes(store.serialize_cdr(msg, msg.__msgtype__, little_endian=False))
        assert cdr_time_ns(big) == ns


# -- waiting for the matches ------------------------------------------------------

class _Endpoint:
    def __init__(self, node_name):
        self.node_name, self.node_namespace = node_name, '/'


class _Graph:
    """The recorder's node as _wait_for_matches sees it: a graph and subscriptions."""

    def __init__(self, publishers):
        self.publishers = publishers              # {topic: [node names]}

    def get_name(self):
        return 'wheelflat_record_live'

    def get_namespace(self):
        return '/'

    def get_publishers_info_by_topic(self, topic):
        return [_Endpoint(name) for name in self.publishers.get(topic, [])]


class _Subscription:
    def __init__(self, count):
        self.count = count

    def get_publisher_count(self):
        return self.count


def _recorder(graph, matched):
    from types import SimpleNamespace
    topics = {name: SimpleNamespace(name=name, sub=_Subscription(count))
              for name, count in matched.items()}
    return SimpleNamespace(node=graph, topics=topics)


class _AnnouncingGraph(_Graph):
    """A graph whose publishers DDS announces in turn: one more topic at each look."""

    def __init__(self, order):
        super().__init__({})
        self.order = list(order)

    def get_topic_names_and_types(self):
        if self.order:
            self.publishers[self.order.pop(0)] = ['track_sim']
        return [(topic, ['any']) for topic in self.publishers]


def test_the_wagon_topics_announced_last_are_found():
    """Axles first, the site's topics a few looks later: all of them are the node's."""
    from wheelflat_ros.commands.record_live import _wait_for_node_topics
    graph = _AnnouncingGraph(['/axle_2/imu', '/axle_3/imu', '/axle_4/imu', '/track/shear_bridges',
                              '/track/rail_accel_1', '/track/rail_accel_2'])
    wheels, site = _wait_for_node_topics(graph, lambda: False, ('wheelflat_record_live', '/'))
    assert wheels == 4
    assert site == ['/track/rail_accel_1', '/track/rail_accel_2', '/track/shear_bridges']


def test_matches_are_not_awaited_for_a_publisher_gone(capsys):
    """A topic whose publishers left the graph (or are the recorder's own) ends the wait."""
    from wheelflat_ros.commands.record_live import _wait_for_matches
    graph = _Graph({'/a': ['track_sim'], '/gone': [], '/own': ['wheelflat_record_live']})
    began = time.monotonic()
    _wait_for_matches(_recorder(graph, {'/a': 1, '/gone': 0, '/own': 0}), 30.0, lambda: False)
    assert time.monotonic() - began < 5.0              # not the 30 s of the wait
    assert capsys.readouterr().err == ''


def test_an_unmatched_publisher_is_awaited_then_warned(capsys):
    from wheelflat_ros.commands.record_live import _wait_for_matches
    graph = _Graph({'/a': ['track_sim'], '/b': ['other']})
    began = time.monotonic()
    _wait_for_matches(_recorder(graph, {'/a': 1, '/b': 0}), 0.3, lambda: False)
    assert time.monotonic() - began >= 0.3
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and '/b' in err and '/a' not in err and '--wait' in err, err


# -- processes ----------------------------------------------------------------------

#: The environment of a process that the test SIGKILLs: UDP only.  Fast DDS
#: (2.14 here) can leave the shared-memory ports of a killed participant in a
#: state where a later participant is matched but receives nothing
#: (Fast DDS's bug reports 5053 and 2811); a fresh-clone CI run once had the --all
#: recorder, started two tests after the kill, running for 300 s with an
#: empty file.  The recorders started after a kill on this test process's
#: domain must not inherit that.  rmw_fastrtps picks its own transports,
#: shared memory included, under ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST,
#: so the range goes back to its default there (None: not set).
NO_SHARED_MEMORY = {'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4', 'ROS_AUTOMATIC_DISCOVERY_RANGE': None}


def shared_memory_files(pid):
    """Return the /dev/shm files (Fast DDS's ports and segments) that process ``pid`` holds."""
    fds = f'/proc/{pid}/fd'
    out = []
    for fd in os.listdir(fds):
        try:
            target = os.readlink(os.path.join(fds, fd))
        except OSError:                  # closed meanwhile
            continue
        if target.startswith('/dev/shm/'):
            out.append(target)
    return out


def record_live(out, *extra, env=None):
    return Process([sys.executable, '-m', 'wheelflat_ros.commands', 'record-live', '--out',
                    str(out), '--quiet', '--wait', str(START_TIMEOUT_S), *extra], env=env)


def wait_for_file(proc, path, size, timeout=START_TIMEOUT_S):
    """Wait until ``path`` holds more than ``size`` bytes (a flush) while ``proc`` runs.

    If it does not, the recorder still running is ended with SIGINT, so that
    the failure shows its report (which topics it subscribed, how many
    messages each got) beside its exit status and stderr.
    """
    def grown():
        if os.path.exists(path) and os.path.getsize(path) > size:
            return os.path.getsize(path)
        return proc.proc.poll() is not None and -1     # ended: no use waiting
    held = wait_for(grown, timeout, f'{path} to grow past {size} bytes', fail=False)
    if held and held > 0:
        return held
    running = proc.proc.poll() is None
    if running:
        proc.proc.send_signal(signal.SIGINT)
        try:
            proc.proc.wait(30.0)
        except subprocess.TimeoutExpired:
            proc.kill()
    proc.join_readers()
    held = os.path.getsize(path) if os.path.exists(path) else 'no file'
    pytest.fail(f'{path} did not grow past {size} bytes in {timeout:g} s ({held}); the recorder '
                f'{"was running" if running else "had ended"}, exit status '
                f'{proc.proc.returncode}; it printed:\n{proc.stdout}\nand said:\n{proc.stderr}')


def stream_messages(path):
    """Return (topic, log_time, data) of every complete message of an MCAP file.

    The non-seeking reader, record by record: a file cut short (a killed
    writer: no summary, no footer, maybe half a chunk) yields what it holds
    up to the cut.
    """
    channels, messages = {}, []
    with open(path, 'rb') as stream:
        try:
            for record in StreamReader(stream, emit_chunks=False).records:
                kind = type(record).__name__
                if kind == 'Channel':
                    channels[record.id] = record.topic
                elif kind == 'Message':
                    messages.append((channels[record.channel_id], record.log_time,
                                     bytes(record.data)))
        except Exception:                # the cut: EndOfFile, or a record cut short
            pass
    return messages


def assert_clean(proc, status):
    assert status == 0, proc.stderr
    assert 'Traceback' not in proc.stdout + proc.stderr, proc.stderr
    assert 'error' not in proc.stderr.lower(), proc.stderr
    assert 'nothing received' not in proc.stderr, proc.stderr


def report_lines(text):
    """{topic: line} of the report ``record-live`` prints."""
    return {line.split()[0]: line for line in text.splitlines() if line.startswith('/')}


@contextlib.contextmanager
def _silent_publisher(node_name: str, topic: str):
    """Run a node ``node_name`` (no parameter services) with a silent publisher on ``topic``."""
    import rclpy
    from rclpy.node import Node
    from std_msgs.msg import String
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = Node(node_name, context=context, start_parameter_services=False)
        node.create_publisher(String, topic, 10)
        yield
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def test_a_silent_recording_says_so(tmp_path, capsys):
    """A matched publisher that publishes nothing: one warning after --wait, a clean bag."""
    out = tmp_path / 'silent'
    with _silent_publisher('silent_test', '/silent_test'):
        assert main(['record-live', '--out', str(out), '--quiet', '--wait', '3',
                     '--duration', '4', '/silent_test']) == 0
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and 'warning: nothing received in the first 3 s (--wait)' in err[0], err
    assert 'although 1 publisher(s) matched' in err[0], err
    assert report_lines(captured.out)['/silent_test'].split()[1:] == ['0', 'messages']
    assert sorted(os.listdir(out)) == ['metadata.yaml', 'silent.mcap']


def test_a_node_that_cannot_be_asked_is_one_warning(tmp_path, capsys):
    """A track_sim without parameter services: one warning line, the bag recorded anyway.

    (Before the module's node starts: it is the root namespace's track_sim.)
    """
    out = tmp_path / 'mute'
    with _silent_publisher('track_sim', '/mute_track_sim'):
        assert main(['record-live', '--out', str(out), '--quiet', '--wait', '2',
                     '--duration', '3', '/mute_track_sim']) == 0
    err = [line for line in capsys.readouterr().err.strip().splitlines()
           if 'nothing received' not in line]
    assert len(err) == 1, err
    assert 'warning: cannot ask /track_sim for its parameters' in err[0], err
    assert 'recording anyway' in err[0] and 'g = 9.81' in err[0], err
    assert sorted(os.listdir(out)) == ['metadata.yaml', 'mute.mcap']


def raw_by_stamp(bag):
    """{topic: {stamp ns: raw CDR bytes}} of a finished bag, with rosbags."""
    out = {}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for connection, _, raw in reader.messages():
            raw = bytes(raw)
            out.setdefault(connection.topic, {})[cdr_time_ns(raw)] = raw
    return out


@pytest.fixture(scope='module')
def node():
    """Run the node in the root namespace, at real_time_factor 1, for the whole module."""
    args = []
    for text in SETTINGS + ['real_time_factor=1.0']:
        name, value = text.split('=')
        args += ['-p', f'{name}:={value}']
    proc = Process([sys.executable, '-m', 'wheelflat_ros.node.track_sim', '--ros-args', *args])
    yield proc
    status = proc.end(signal.SIGINT)
    assert status == 0, proc.stderr


@pytest.fixture(scope='module')
def live(node, tmp_path_factory):
    """Record the node's topics (defaults) for RECORD_S s after the first flush; SIGINT."""
    out = tmp_path_factory.mktemp('live') / 'site' / 'live1'
    before_ns = time.time_ns()
    proc = record_live(out)
    try:
        wait_for_file(proc, out / 'live1.mcap', 100_000)
        time.sleep(RECORD_S)
        wait_for_file(proc, out / 'live1.mcap', 400_000, timeout=60.0)   # on a busy machine
        status = proc.end(signal.SIGINT)
    finally:
        proc.kill()
    print(proc.stdout)
    return {'out': out, 'proc': proc, 'status': status, 'span_ns': (before_ns, time.time_ns())}


@pytest.mark.slow
def test_sigint_closes_a_complete_bag(live):
    assert_clean(live['proc'], live['status'])
    out = live['out']
    assert sorted(os.listdir(out)) == ['live1.mcap', 'metadata.yaml', 'params.yaml']
    with open(out / 'metadata.yaml', encoding='utf-8') as stream:
        meta = yaml.safe_load(stream)['rosbag2_bagfile_information']
    assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap'
    topics = {t['topic_metadata']['name']: t for t in meta['topics_with_message_count']}
    assert {name: t['topic_metadata']['type'] for name, t in topics.items()} == \
        {**TYPES, REPORT: STATUS_TYPES[REPORT]}            # the report by default
    for name, entry in topics.items():
        (qos,) = entry['topic_metadata']['offered_qos_profiles']   # the node's, as offline
        assert qos['reliability'] == 'reliable'
        if name == REPORT:                  # kept for late joiners (the depth is not shared)
            assert qos['durability'] == 'transient_local'
        else:
            assert qos['depth'] == 1000


@pytest.mark.slow
def test_the_bag_holds_the_nodes_parameters(live):
    """params.yaml beside the bag: the node's parameters, asked of its parameter services.

    ``plot`` then takes g (and the time step) from it instead of assuming them.
    """
    from wheelflat_ros.commands.plot import bag_params
    params = bag_params(str(live['out']))
    assert params is not None
    expected = resolve_params(None, SETTINGS + ['real_time_factor=1.0'])   # the node's
    assert params == expected
    text = (live['out'] / 'params.yaml').read_text()
    assert 'Do not edit' not in text and '/track_sim' in text


@pytest.mark.slow
def test_live_bag_has_no_gaps(live):
    """Every topic's stamps are a contiguous stretch of its grid, and the report says so."""
    lines = report_lines(live['proc'].stdout)
    assert set(lines) == set(TYPES) | {REPORT}
    counts = {}
    with open(live['out'] / 'live1.mcap', 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        stamps = {}
        for _, channel, message, decoded in reader.iter_decoded_messages():
            time_msg = decoded.clock if channel.topic == '/clock' else decoded.header.stamp
            stamps.setdefault(channel.topic, []).append(
                time_msg.sec * 1_000_000_000 + time_msg.nanosec)
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    # the report: one per passage ended, at one of its samples' stamps; being transient
    # local, the last ones published before the recording began come first
    report = stamps.pop(REPORT, [])
    samples = stamps['/wheel/contact_force']
    during = [stamp for stamp in report if stamp >= samples[0]]
    assert during and set(during) <= set(samples), report
    assert all(stamp % SAMPLE_NS == 0 for stamp in report), report
    for topic, values in stamps.items():
        step = CLOCK_NS if topic == '/clock' else SAMPLE_NS
        values = np.array(values)
        assert len(values) > (20 if topic == '/clock' else 200), topic
        np.testing.assert_array_equal(np.diff(values), step, err_msg=topic)
        assert values[0] % step == 0, topic
        g = stamp_gaps(values)
        assert (g['missing'], g['period_ns']) == (0, step)
        line = lines[topic]
        assert f'{counts[topic]} messages' in line and ': 0 missing in 0 gaps' in line, line
        assert '0 repeated, 0 backwards' in line, line
    print({t: len(v) for t, v in stamps.items()})


@pytest.mark.slow
def test_live_receive_times_are_the_system_clock(live):
    data = bags.read(live['out'])
    first, last = live['span_ns']
    for topic, fields in data.items():
        received = fields['receive_ns']
        assert np.all(np.diff(received) >= 0), topic
        assert first <= received[0] and received[-1] <= last, topic
    rate = sum(len(f['receive_ns']) for f in data.values()) / (
        (max(f['receive_ns'][-1] for f in data.values())
         - min(f['receive_ns'][0] for f in data.values())) * 1e-9)
    print(f'recorded {rate:.0f} messages/s')


@pytest.mark.slow
def test_live_samples_equal_the_offline_bag(live, tmp_path):
    """Each live message is byte for byte the offline bag's message of the same stamp."""
    got = raw_by_stamp(live['out'])
    last_ns = max(max(by_stamp) for by_stamp in got.values())
    offline = tmp_path / 'offline'
    # 10 ms more: a passage's report is stamped at its last sample, before its last step
    assert main(record_argv(offline, duration_s=last_ns * 1e-9 + 0.01)) == 0
    want = raw_by_stamp(offline)
    # the offline bag has /diagnostics too: the recorder's own, not the node's
    assert set(got) == set(want) - {'/diagnostics'} == set(TYPES) | {REPORT}
    for topic, by_stamp in got.items():
        assert set(by_stamp) <= set(want[topic]), topic
        for ns, raw in by_stamp.items():
            kind = STATUS_ARRAY if topic == '/site/passage_report' else None
            assert same_message(raw, want[topic][ns], kind), (topic, ns)
    print({t: len(v) for t, v in got.items()}, 'messages equal, up to', last_ns * 1e-9, 's')


@pytest.mark.slow
def test_sigkill_keeps_what_was_flushed(node, tmp_path):
    """A killed recorder leaves the MCAP chunks it flushed, readable without the summary.

    Over a non-empty directory given with ``--force``, with two named topics.
    """
    out = tmp_path / 'killed'
    out.mkdir()
    (out / 'metadata.yaml').write_text('replaced')      # an old bag: --force replaces it
    proc = record_live(out, 'wheel/contact_force', '/clock', '--force', env=NO_SHARED_MEMORY)
    path = out / 'killed.mcap'
    try:
        size = wait_for_file(proc, path, 50_000)
        assert shared_memory_files(proc.proc.pid) == [], 'the killed recorder would hold SHM'
        wait_for_file(proc, path, size, timeout=30.0)         # one more flush
        before = stream_messages(path)
        killed_ns = time.time_ns()
        proc.proc.send_signal(signal.SIGKILL)
        proc.proc.wait(30.0)
    finally:
        proc.kill()
    assert sorted(os.listdir(out)) == ['killed.mcap', 'params.yaml']   # no metadata.yaml
    after = stream_messages(path)
    assert len(after) >= len(before) > 0
    assert after[:len(before)] == before
    stamps = {}
    for topic, _, data in after:
        stamps.setdefault(topic, []).append(cdr_time_ns(data))
    assert set(stamps) == {'/wheel/contact_force', '/clock'}
    for topic, values in stamps.items():
        step = CLOCK_NS if topic == '/clock' else SAMPLE_NS
        np.testing.assert_array_equal(np.diff(values), step, err_msg=topic)
    lost_s = (killed_ns - max(t for _, t, _ in after)) * 1e-9
    print(f'SIGKILL: {len(after)} messages survive ({len(before)} were on disk just before), '
          f'the last received {lost_s:.3f} s before the kill (flush every {FLUSH_S} s)')
    try:                                  # reading a killed bag: the reader's work, not here
        data = bags.reader.info(out)
        assert sum(t['count'] for t in data['topics']) >= len(before)
    except bags.BagError as exc:
        print(f'bag-info cannot read the killed bag yet: {exc}')


@pytest.mark.slow
def test_duration_sqlite3_and_sim_time(node, tmp_path):
    """``--duration`` ends the recording cleanly; receive times from /clock."""
    out = tmp_path / 'db'
    proc = record_live(out, '--duration', '2', '--storage', 'sqlite3', '--use-sim-time',
                       '/wheel/state')
    try:
        proc.proc.wait(START_TIMEOUT_S + 60.0)
    finally:
        proc.kill()
    proc.join_readers()
    assert_clean(proc, proc.proc.returncode)
    assert sorted(os.listdir(out)) == ['db.db3', 'metadata.yaml', 'params.yaml']
    state = bags.read(out)['/wheel/state']
    assert len(state['stamp_ns']) > 0
    np.testing.assert_array_equal(np.diff(state['stamp_ns']), SAMPLE_NS)
    received = state['receive_ns']
    assert np.all(received % CLOCK_NS == 0) and np.all(np.diff(received) >= 0)
    # Every receive time is a /clock time (0 would mean no tick came at all).
    # Messages received before the first tick get the first tick's time; the
    # later ones the latest tick's, most within a tick or two of their stamps.
    # (On a busy machine the first tick can come late: the check is on what
    # came after it, which a fresh-clone CI run once found empty.  And a
    # recorder that falls behind takes a batch of messages after later ticks:
    # a fresh-clone CI run on a loaded machine saw one 42 ms late.  The other
    # way round, the middleware can deliver /clock's reader behind the
    # samples' reader: another such run had messages stamped up to 131 ms
    # after the latest tick received before them, as a node's sim-time clock
    # would read too.  Neither tail has a bound on a loaded machine, so the
    # bound is on the median, which a wrong clock would still move.)
    assert np.all(received > 0)
    later = received > received[0]
    lag = (state['stamp_ns'] - received)[later]
    assert lag.size and -CLOCK_NS <= np.median(lag) <= 2 * CLOCK_NS, (lag.min(), lag.max())
    assert ': 0 missing in 0 gaps' in report_lines(proc.stdout)['/wheel/state']


@pytest.mark.slow
def test_sigterm_and_all(node, tmp_path):
    """``--all`` records the node's topics and its /diagnostics; SIGTERM ends it cleanly."""
    out = tmp_path / 'all'
    proc = record_live(out, '--all')
    try:
        wait_for_file(proc, out / 'all.mcap', 50_000)
        status = proc.end(signal.SIGTERM)
    finally:
        proc.kill()
    assert_clean(proc, status)
    with AnyReader([out], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        found = {c.topic: c.msgtype for c in reader.connections}
    assert set(TYPES) | {'/diagnostics'} <= set(found), found
    assert found['/diagnostics'] == 'diagnostic_msgs/msg/DiagnosticArray'
    lines = report_lines(proc.stdout)
    assert ': 0 missing in 0 gaps' in lines['/wheel/contact_force'], proc.stdout
    print(proc.stdout)


@pytest.mark.slow
def test_failure_mid_way_is_one_line(node, tmp_path, capsys, monkeypatch):
    """A write that fails (here a full disk at the first flush) ends with exit 1, one line."""
    from wheelflat_ros.bags import writer

    def full(self):
        raise OSError(28, 'No space left on device')

    monkeypatch.setattr(writer.RawBagWriter, 'flush', full)
    out = tmp_path / 'full_disk'
    assert main(['record-live', '--out', str(out), '--quiet', '--wait', str(START_TIMEOUT_S),
                 '/wheel/state']) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(PREFIX), err
    assert 'No space left on device' in err[0] and '--out' in err[0], err
    assert 'metadata.yaml' not in os.listdir(out)            # not presented as complete


# -- bad input: one line, exit 2, nothing written ------------------------------------

def _refused(capsys, argv, named):
    refused(capsys, main(argv), named)


def test_existing_non_empty_out_needs_force(tmp_path, capsys):
    out = tmp_path / 'full'
    out.mkdir()
    (out / 'keep.txt').write_text('mine')
    _refused(capsys, ['record-live', '--out', str(out)], '--force')
    assert os.listdir(out) == ['keep.txt']
    # --force replaces a bag only
    _refused(capsys, ['record-live', '--out', str(out), '--force'], 'holds no metadata.yaml')
    assert os.listdir(out) == ['keep.txt']


@pytest.mark.parametrize('extra, named', [
    (['--storage', 'rosbag'], '--storage'),
    (['--duration', '0'], '--duration'),
    (['--duration', 'nan'], '--duration'),
    (['--wait', '-1'], '--wait'),
    (['--depth', '0'], '--depth'),
    (['--all', '/wheel/state'], '--all'),
    (['wheel//state'], "'wheel//state'"),
    (['--wait', '0.3', '/no/such/topic'], "'/no/such/topic'"),
])
def test_bad_input(capsys, tmp_path, extra, named):
    out = tmp_path / 'never'
    _refused(capsys, ['record-live', '--out', str(out)] + extra, named)
    assert os.listdir(tmp_path) == []


def test_unwritable_out(capsys, tmp_path):
    blocker = tmp_path / 'file'
    blocker.write_text('x')
    _refused(capsys, ['record-live', '--out', str(blocker / 'bag'), '--wait', '0.3'], '--out')
    _refused(capsys, ['record-live', '--out', str(blocker), '--wait', '0.3'], '--out')
    assert os.listdir(tmp_path) == ['file'] and blocker.read_text() == 'x'
