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

"""``wheelflat-sim view``: the node's topics over the Foxglove WebSocket protocol.

The client is an independent one: ``@foxglove/ws-protocol``'s FoxgloveClient
over ``ws``, the messages decoded with ``@foxglove/rosmsg2-serialization``
(test/foxglove_client/client.js; the npm packages pinned by its
package-lock.json, installed by ``make venv`` with ``npm ci``, or by
:func:`npm_client` here).  Its tests are skipped, saying why, only when npm
cannot reach its registry (or is not installed).

One node runs for the module, in the namespace /site_v on this test
process's DDS domain (conftest.py), at real_time_factor 1 with the short
passages of bag_scenario.py (a site report every 13 ms of simulated time),
and one bridge serves it.  The tests check the advertised channels and
schemas, a subscription's messages against what an rclpy subscriber of the
same test receives (every sample of the 2 kHz grid, the values equal),
100 connections made and dropped, a client that reads nothing (the bridge's
memory within :data:`MEMORY_BOUND_MB`, another client served in full
meanwhile) and the node restarting.  Rates and memory are printed, not
asserted, except the memory bound.
"""

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading

import pytest

# conftest.py has set this process's own DDS domain (ROS_DOMAIN_ID).

pytest.importorskip('rclpy')
pytest.importorskip('foxglove')

from bag_scenario import SAMPLE_NS, SETTINGS  # noqa: E402
from harness import Process, refused, ROOT, wait_for  # noqa: E402
from wheelflat_ros.commands.main import main  # noqa: E402
from wheelflat_ros.node import ws_front  # noqa: E402
from wheelflat_ros.topics.cdr import typestore  # noqa: E402

CLIENT_DIR = os.path.join(ROOT, 'test', 'foxglove_client')
LEGACY = 'foxglove.websocket.v1'
SDK = 'foxglove.sdk.v1'
NAMESPACE = '/site_v'
#: The first start of the node may compile the numba kernels.
START_TIMEOUT_S = 300.0
#: Most the bridge's resident memory may grow while a client reads nothing.
MEMORY_BOUND_MB = 64.0
#: The node's channels (root-namespace names, whatever its namespace) and their types.
CHANNELS = {
    '/clock': 'rosgraph_msgs/msg/Clock',
    '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
    '/wheel/contact_force': 'geometry_msgs/msg/WrenchStamped',
    '/axlebox/imu': 'sensor_msgs/msg/Imu',
    '/track/sleepers': 'sensor_msgs/msg/JointState',
    '/wheel/state': 'sensor_msgs/msg/JointState',
    '/track/shear_bridges': 'sensor_msgs/msg/JointState',
    '/track/rail_accel_1': 'sensor_msgs/msg/Imu',
    '/track/rail_accel_2': 'sensor_msgs/msg/Imu',
    '/track/markers': 'visualization_msgs/msg/MarkerArray',
    '/site/passage_report': 'diagnostic_msgs/msg/DiagnosticArray',
}
#: npm's error codes of a registry out of reach: only these skip the client tests.
UNREACHABLE = ('ENOTFOUND', 'EAI_AGAIN', 'ECONNREFUSED', 'ECONNRESET', 'ETIMEDOUT',
               'ENETUNREACH', 'EHOSTUNREACH', 'ERR_SOCKET_TIMEOUT')


# -- the handshake rewriting (no network) ----------------------------------------------

def _request(*protocol_lines):
    lines = ['GET / HTTP/1.1', 'Host: 127.0.0.1:8765', 'Upgrade: websocket',
             'Connection: Upgrade', 'Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==',
             'Sec-WebSocket-Version: 13']
    lines += [f'Sec-WebSocket-Protocol: {p}' for p in protocol_lines]
    return '\r\n'.join(lines).encode()


def test_a_legacy_client_asks_the_sdk_for_its_name():
    head, legacy = ws_front.rewrite_request(_request(LEGACY))
    assert legacy
    assert ws_front.offered_subprotocols(head) == [SDK]
    assert head.count(b'\r\n') == _request(LEGACY).count(b'\r\n')


@pytest.mark.parametrize('offered', [[SDK], [f'{LEGACY}, {SDK}'], [LEGACY, 'foxglove.sdk.v1.1'],
                                     ['other'], []])
def test_other_handshakes_pass_unchanged(offered):
    request = _request(*offered)
    assert ws_front.rewrite_request(request) == (request, False)


def test_the_answer_names_the_legacy_subprotocol():
    ok = (b'HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n'
          b'sec-websocket-protocol: foxglove.sdk.v1\r\nSec-WebSocket-Accept: abc=')
    answer = ws_front.rewrite_response(ok)
    assert ws_front.offered_subprotocols(answer) == [LEGACY]
    assert b'Sec-WebSocket-Accept: abc=' in answer
    refusal = b'HTTP/1.1 400 Bad Request\r\ncontent-length: 3'
    assert ws_front.rewrite_response(refusal) == refusal


# -- the command's refusals ----------------------------------------------------------------

@pytest.mark.parametrize('argv, named', [
    (['--port', '70000'], '--port'), (['--port', 'x'], '--port'),
    (['--address', 'somewhere'], '--address'), (['--namespace', '1site'], '--namespace')])
def test_bad_options_are_one_line(capsys, argv, named):
    refused(capsys, main(['view', *argv]), named)


def test_a_taken_port_is_one_line(capsys):
    with socket.socket() as taken:
        taken.bind(('127.0.0.1', 0))
        taken.listen(1)
        status = main(['view', '--port', str(taken.getsockname()[1])])
    assert status == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'cannot listen on 127.0.0.1' in err[0], err


def test_only_another_address_than_loopback_is_warned():
    from wheelflat_ros.commands.view import exposure_warning
    assert exposure_warning('127.0.0.1') is None and exposure_warning('::1') is None
    line = exposure_warning('0.0.0.0')
    assert 'anyone who reaches' in line and 'read the streams' in line


# -- the npm client ----------------------------------------------------------------------

@pytest.fixture(scope='module')
def npm_client():
    """Return the client script; ``npm ci`` runs here if ``make venv`` has not (skip offline)."""
    if shutil.which('node') is None or shutil.which('npm') is None:
        pytest.skip('node or npm is not installed: the Foxglove client cannot run')
    if not os.path.isdir(os.path.join(CLIENT_DIR, 'node_modules', '@foxglove', 'ws-protocol')):
        done = subprocess.run(['npm', 'ci', '--no-audit', '--no-fund'], cwd=CLIENT_DIR,
                              capture_output=True, text=True, timeout=600)
        if done.returncode != 0:
            text = done.stdout + done.stderr
            if any(code in text for code in UNREACHABLE):
                pytest.skip(f'npm cannot reach its registry: {text.strip().splitlines()[-1]}')
            pytest.fail(f'npm ci failed:\n{text}')
    return os.path.join(CLIENT_DIR, 'client.js')


def run_client(npm_client, url, *args, timeout=120):
    """Run client.js to its end; return its JSON lines."""
    done = subprocess.run(['node', npm_client, url, *args], capture_output=True, text=True,
                          timeout=timeout)
    lines = [json.loads(line) for line in done.stdout.splitlines() if line.startswith('{')]
    assert done.returncode == 0, (done.returncode, done.stderr, lines[-5:])
    return lines


class Watcher:
    """client.js running in the background, its lines parsed as they come."""

    def __init__(self, npm_client, url, *args):
        self.proc = subprocess.Popen(['node', npm_client, url, *args], stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True)
        self.lines = []
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self):
        for line in self.proc.stdout:
            if line.startswith('{'):
                self.lines.append(json.loads(line))

    def messages(self, topic):
        return [e for e in list(self.lines) if e['event'] == 'message' and e['topic'] == topic]

    def close(self):
        if self.proc.poll() is None:
            self.proc.terminate()
        self.proc.wait(10)
        self._thread.join(5)


def test_the_sdk_alone_refuses_the_legacy_subprotocol(npm_client):
    """What the front is for: the SDK's server answers 400 to ``foxglove.websocket.v1``."""
    import foxglove
    server = foxglove.start_server(host='127.0.0.1', port=0, context=foxglove.Context())
    try:
        url = f'ws://127.0.0.1:{server.port}'
        lines = run_client(npm_client, url, '--protocols', LEGACY, '--seconds', '1')
        assert not any(e['event'] == 'open' for e in lines), lines
        assert any(e['event'] == 'error' and '400' in e['message'] for e in lines), lines
        lines = run_client(npm_client, url, '--protocols', SDK, '--seconds', '1')
        assert {'event': 'open', 'protocol': SDK} in lines, lines
    finally:
        server.stop()


# -- the node and the bridge ---------------------------------------------------------------

def node_argv():
    args = ['-r', f'__ns:={NAMESPACE}']
    for text in SETTINGS + ['real_time_factor=1.0']:
        name, value = text.split('=')
        args += ['-p', f'{name}:={value}']
    return [sys.executable, '-m', 'wheelflat_ros.node.track_sim', '--ros-args', *args]


class Site:
    """The module's node (restartable) and bridge."""

    def __init__(self):
        self.node = Process(node_argv())
        self.bridge = Process([sys.executable, '-m', 'wheelflat_ros.commands', 'view',
                               '--namespace', NAMESPACE, '--port', '0'])
        self.bridge.wait_for_line('serving', 60.0)
        line = next(x for x in self.bridge.err if 'serving' in x)
        self.url = line.split(' at ', 1)[1].split()[0]

    def restart_node(self):
        assert self.node.end(signal.SIGINT) == 0, self.node.stderr
        self.node = Process(node_argv())

    def bridge_handles(self):
        """Return the bridge's open file descriptors and threads."""
        pid = self.bridge.proc.pid
        with open(f'/proc/{pid}/status', encoding='ascii') as stream:
            threads = next(int(line.split()[1]) for line in stream if line.startswith('Threads:'))
        return len(os.listdir(f'/proc/{pid}/fd')), threads

    def bridge_rss_mb(self):
        with open(f'/proc/{self.bridge.proc.pid}/status', encoding='ascii') as stream:
            for line in stream:
                if line.startswith('VmRSS:'):
                    return int(line.split()[1]) / 1024.0
        return float('nan')


@pytest.fixture(scope='module')
def site():
    site = Site()
    yield site
    try:
        assert site.bridge.proc.poll() is None, site.bridge.stderr      # alive throughout
        assert site.bridge.end(signal.SIGINT) == 0, site.bridge.stderr
    finally:
        site.bridge.kill()
        assert site.node.end(signal.SIGINT) == 0, site.node.stderr


@pytest.fixture(scope='module')
def ros():
    """Yield an rclpy node of the test, its executor spun in a thread."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node(f'test_view_{os.getpid()}', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    yield node
    executor.shutdown(timeout_sec=1.0)
    node.destroy_node()
    rclpy.try_shutdown(context=context)


def wait_for_samples(npm_client, site, timeout=START_TIMEOUT_S):
    """Wait until a client gets the node's contact force through the bridge."""
    def flowing():
        lines = run_client(npm_client, site.url, '--subscribe', '/wheel/contact_force',
                           '--seconds', '1')
        return any(e['event'] == 'message' for e in lines)
    wait_for(flowing, timeout, lambda: f'samples through the bridge; node:\n'
             f'{site.node.stderr[-2000:]}\nbridge:\n{site.bridge.stderr[-2000:]}', interval=1.0)


def stamp_ns(message):
    return message['header']['stamp']['sec'] * 1_000_000_000 + message['header']['stamp'][
        'nanosec']


@pytest.mark.slow
@pytest.mark.parametrize('protocols', [[LEGACY], [SDK]], ids=['lichtblick', 'foxglove'])
def test_channels_and_schemas(npm_client, site, protocols):
    wait_for_samples(npm_client, site)
    lines = run_client(npm_client, site.url, '--protocols', ','.join(protocols),
                       '--subscribe', 'all', '--count', '--seconds', '1.5')
    assert {'event': 'open', 'protocol': protocols[0]} in lines
    assert not [e for e in lines if e['event'] in ('status', 'error')], lines   # no refusal
    (counts,) = [e['counts'] for e in lines if e['event'] == 'counts']
    sample_topics = {t for t in CHANNELS if t not in ('/diagnostics', '/site/passage_report',
                                                      '/track/markers')}
    assert sample_topics <= set(counts), counts      # each subscription delivers
    (info,) = [e['info'] for e in lines if e['event'] == 'serverInfo']
    assert 'time' in info['capabilities'] and info['supportedEncodings'] == ['cdr']
    channels = {e['channel']['topic']: e['channel'] for e in lines if e['event'] == 'advertise'}
    assert set(CHANNELS) <= set(channels), sorted(channels)
    assert not [t for t in channels if t.startswith(NAMESPACE)]        # root-namespace names
    store = typestore()
    for topic, msgtype in CHANNELS.items():
        channel = channels[topic]
        assert (channel['encoding'], channel['schemaEncoding'], channel['schemaName']) == \
            ('cdr', 'ros2msg', msgtype)
        assert channel['schema'] == store.generate_msgdef(msgtype, ros_version=2)[0]


@pytest.mark.slow
def test_a_subscription_gets_every_sample_as_published(npm_client, site, ros):
    """The client's contact forces and pad forces: the 2 kHz grid whole, the rclpy values."""
    from geometry_msgs.msg import WrenchStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    wait_for_samples(npm_client, site)
    published = {'/wheel/contact_force': {}, '/track/sleepers': {}}

    def keep(topic, value):
        def take(msg):
            published[topic][msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec] = \
                value(msg)
        return take
    qos = QoSProfile(depth=4000, reliability=ReliabilityPolicy.RELIABLE)
    subs = [ros.create_subscription(WrenchStamped, NAMESPACE + '/wheel/contact_force',
                                    keep('/wheel/contact_force', lambda m: m.wrench.force.z), qos),
            ros.create_subscription(JointState, NAMESPACE + '/track/sleepers',
                                    keep('/track/sleepers', lambda m: list(m.effort)), qos)]
    try:
        lines = run_client(npm_client, site.url, '--subscribe',
                           '/wheel/contact_force,/track/sleepers', '--seconds', '3')
    finally:
        for sub in subs:
            ros.destroy_subscription(sub)
    for topic, value in (('/wheel/contact_force', lambda m: m['wrench']['force']['z']),
                         ('/track/sleepers', lambda m: m['effort'])):
        got = [e for e in lines if e['event'] == 'message' and e['topic'] == topic]
        stamps = [stamp_ns(e['message']) for e in got]
        print(f'{topic}: {len(got)} messages through the bridge in 3 s')
        assert len(got) > 100, topic
        assert [int(e['timestamp']) for e in got] == stamps            # log time = the stamp
        steps = {b - a for a, b in zip(stamps, stamps[1:])}
        assert steps == {SAMPLE_NS}, (topic, sorted(steps)[:5])        # every sample, in order
        both = [(value(e['message']), published[topic][s]) for e, s in zip(got, stamps)
                if s in published[topic]]
        assert len(both) > 100, (topic, len(both))
        assert all(a == b for a, b in both), topic


@pytest.mark.slow
def test_a_hundred_connections_come_and_go(npm_client, site):
    wait_for_samples(npm_client, site)
    before, (fds, threads) = site.bridge_rss_mb(), site.bridge_handles()
    lines = run_client(npm_client, site.url, '--cycles', '100', timeout=300)
    assert lines[-1] == {'event': 'cycles', 'done': 100}, lines[-3:]
    after = site.bridge_rss_mb()
    print(f'bridge memory {before:.1f} MB before 100 connections, {after:.1f} MB after')
    assert after - before < MEMORY_BOUND_MB
    # every connection's sockets and relay threads are gone again
    wait_for(lambda: site.bridge_handles()[0] <= fds + 2 and site.bridge_handles()[1] <= threads,
             30.0, lambda: f'the connections closed: {site.bridge_handles()} (fds, threads), '
             f'{(fds, threads)} before')
    lines = run_client(npm_client, site.url, '--subscribe', '/wheel/contact_force',
                       '--seconds', '1.5')
    assert [e for e in lines if e['event'] == 'message']


def _stalled_client(url):
    """Open a WebSocket (legacy name), subscribe to every channel, and read nothing after."""
    host, port = url[len('ws://'):].rsplit(':', 1)
    sock = socket.create_connection((host, int(port)))
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    sock.sendall(_request(LEGACY) + b'\r\n\r\n')
    data = b''
    while b'\r\n\r\n' not in data:
        data += sock.recv(1)                      # the head only: the frames follow
    assert b' 101 ' in data.split(b'\r\n', 1)[0], data[:200]
    ids = []
    while len(set(ids)) < len(CHANNELS):          # serverInfo, then the advertisements
        opcode, text = _read_frame(sock)
        if opcode == 1 and b'"op":"advertise"' in text:
            ids += [c['id'] for c in json.loads(text)['channels']]
    subscribe = json.dumps({'op': 'subscribe', 'subscriptions': [
        {'id': i, 'channelId': c} for i, c in enumerate(sorted(set(ids)))]}).encode()
    sock.sendall(_frame(subscribe))
    return sock


def _recv_exactly(sock, n):
    data = b''
    while len(data) < n:
        chunk = sock.recv(n - len(data))
        assert chunk, 'the bridge closed the connection'
        data += chunk
    return data


def _read_frame(sock):
    """Read one (unmasked) server frame whole; return its opcode and payload."""
    head = _recv_exactly(sock, 2)
    size = head[1] & 0x7F
    if size == 126:
        size = int.from_bytes(_recv_exactly(sock, 2), 'big')
    elif size == 127:
        size = int.from_bytes(_recv_exactly(sock, 8), 'big')
    return head[0] & 0x0F, _recv_exactly(sock, size)


def _server_frames(sock, count):
    """Read ``count`` frames from ``sock``; return their opcodes and first payload bytes."""
    return [(opcode, payload[:1]) for opcode, payload in
            (_read_frame(sock) for _ in range(count))]


def _frame(payload: bytes) -> bytes:
    """Return ``payload`` as a masked WebSocket text frame (what a client sends)."""
    mask = os.urandom(4)
    head = bytes([0x81])
    n = len(payload)
    if n < 126:
        head += bytes([0x80 | n])
    else:
        head += bytes([0x80 | 126]) + n.to_bytes(2, 'big')
    return head + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(payload))


@pytest.mark.slow
def test_a_client_that_reads_nothing(npm_client, site, ros):
    """The bridge's memory stays within the bound; another client is served in full."""
    from diagnostic_msgs.msg import DiagnosticArray
    wait_for_samples(npm_client, site)
    factors = []

    def diagnostics(msg):
        for status in msg.status:
            for kv in status.values:
                if kv.key == 'real_time_factor_achieved':
                    factors.append(float(kv.value))
    sub = ros.create_subscription(DiagnosticArray, '/diagnostics', diagnostics, 10)
    before = site.bridge_rss_mb()
    stalled = _stalled_client(site.url)
    try:
        lines = run_client(npm_client, site.url, '--subscribe', '/wheel/contact_force',
                           '--seconds', '8')
        peak = site.bridge_rss_mb()
        stalled.settimeout(10.0)
        frames = _server_frames(stalled, 2000)        # what waited for it: its messages
    finally:
        stalled.close()
        ros.destroy_subscription(sub)
    assert (2, b'\x01') in frames                     # binary, op 1: message data
    print(f'bridge memory {before:.1f} MB, {peak:.1f} MB with a client reading nothing; '
          f"the node's real-time factor meanwhile: {factors}")
    assert peak - before < MEMORY_BOUND_MB
    stamps = [stamp_ns(e['message']) for e in lines if e['event'] == 'message']
    assert len(stamps) > 100
    assert {b - a for a, b in zip(stamps, stamps[1:])} == {SAMPLE_NS}
    assert site.bridge.proc.poll() is None


@pytest.mark.slow
def test_the_node_restarting(npm_client, site):
    """A client connected across a restart of the node gets the new node's samples."""
    wait_for_samples(npm_client, site)
    watcher = Watcher(npm_client, site.url, '--subscribe', '/wheel/contact_force',
                      '--seconds', '600')
    try:
        wait_for(lambda: watcher.messages('/wheel/contact_force'), 30.0, 'the first samples')
        site.restart_node()
        last = stamp_ns(watcher.messages('/wheel/contact_force')[-1]['message'])

        def restarted():
            return any(stamp_ns(e['message']) < last
                       for e in watcher.messages('/wheel/contact_force'))
        wait_for(restarted, START_TIMEOUT_S, lambda: f'samples of the new node; bridge:\n'
                 f'{site.bridge.stderr[-2000:]}', interval=0.5)
    finally:
        watcher.close()
    assert site.bridge.proc.poll() is None
    wait_for_samples(npm_client, site)                     # a new client too


# -- the layout ------------------------------------------------------------------------------

LAYOUT = os.path.join(ROOT, 'config', 'foxglove', 'site.json')


def layout_paths():
    """Return every message path of the shipped layout's panels: (panel, topic, fields)."""
    with open(LAYOUT, encoding='utf-8') as stream:
        layout = json.load(stream)
    found = []
    for panel, config in layout['configById'].items():
        texts = [p['value'] for p in config.get('paths', [])]
        texts += [config[k] for k in ('topicPath', 'topicToRender') if config.get(k)]
        texts += list(config.get('topics', {}))
        for text in texts:
            topic, _, fields = text.partition('.')
            found.append((panel, topic, fields))
    return layout, found


def resolve_fields(store, msgtype, fields):
    """Return the type a message path's fields reach from ``msgtype``; fail if one is not there."""
    from rosbags.typesys.store import Nodetype
    current = ('name', msgtype)
    for part in [p for p in fields.replace('[', '.[').split('.') if p]:
        if part.startswith('['):
            assert current[0] == 'array', (msgtype, fields, part)
            current = current[1]
            continue
        assert current[0] == 'name', (msgtype, fields, part)
        names = dict(store.fielddefs[current[1]][1])
        assert part in names, f'{msgtype} has no field {part!r} ({fields})'
        kind, detail = names[part]
        if kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            sub_kind, sub = detail[0]
            current = ('array', ('name', sub) if sub_kind == Nodetype.NAME else ('base', sub))
        elif kind == Nodetype.NAME:
            current = ('name', detail)
        else:
            current = ('base', detail)
    return current


def test_the_layout_shows_the_nodes_channels():
    """Each path of each panel is a channel of the node, and its fields are in the type."""
    layout, paths = layout_paths()
    store = typestore()
    assert set(layout) >= {'configById', 'layout', 'globalVariables', 'userNodes'}
    kinds = {panel.split('!')[0] for panel, _, _ in paths}
    assert kinds >= {'3D', 'Plot', 'Table', 'StateTransitions', 'DiagnosticSummary'}
    for panel, topic, fields in paths:
        assert topic in CHANNELS, (panel, topic)
        end = resolve_fields(store, CHANNELS[topic], fields)
        if panel.startswith(('Plot', 'StateTransitions')):
            assert end[0] == 'base', (panel, topic, fields)          # a number to draw
    placed = json.dumps(layout['layout'])
    assert all(f'"{panel}"' in placed for panel in layout['configById'])
    topics = {topic for _, topic, _ in paths}
    assert {'/track/markers', '/wheel/contact_force', '/track/sleepers', '/axlebox/imu',
            '/track/rail_accel_1', '/track/shear_bridges', '/site/passage_report',
            '/diagnostics'} <= topics


def test_a_bag_of_record_holds_the_layouts_topics(tmp_path):
    """A bag of ``wheelflat-sim record``: the layout's topics (but the live markers), alike."""
    from mcap.reader import make_reader
    from bag_scenario import record_argv
    out = tmp_path / 'bag'
    assert main(record_argv(out, passages=1)) == 0
    (path,) = out.glob('*.mcap')
    with open(path, 'rb') as stream:
        summary = make_reader(stream).get_summary()
    schemas = {s.id: s for s in summary.schemas.values()}
    bag = {c.topic: schemas[c.schema_id] for c in summary.channels.values()}
    store = typestore()
    _, paths = layout_paths()
    for topic in {t for _, t, _ in paths} - {'/track/markers'}:
        assert topic in bag, topic
        schema = bag[topic]
        assert (schema.name, schema.encoding) == (CHANNELS[topic], 'ros2msg'), topic
        assert schema.data.decode() == store.generate_msgdef(CHANNELS[topic], ros_version=2)[0]
