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

"""The node as a process: bad start-up input, SIGINT/SIGTERM, the launch file.

The node runs as ``python -m wheelflat_ros.node.track_sim`` (what the
``track_sim`` console script calls), in a namespace of its own with /clock
and /diagnostics remapped into it (other nodes on the same DDS domain
cannot mix in).  Exit times are printed, not asserted.
"""

import ast
import os
import signal
import subprocess
import sys
import threading
import time

import pytest

os.environ['ROS_DOMAIN_ID'] = str(1 + os.getpid() % 100)
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
NS = f'/wheelflat_process_test_{os.getpid()}'

rclpy = pytest.importorskip('rclpy')

from geometry_msgs.msg import WrenchStamped  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import QoSProfile  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PARAMS = os.path.join(ROOT, 'config', 'params.yaml')
LAUNCH = os.path.join(ROOT, 'launch', 'track_sim.launch.py')
SHORT = ['-p', 'start_position_m:=5.435', '-p', 'end_position_m:=5.475']
#: The first start may compile the numba kernels.
START_TIMEOUT_S = 300.0


def node_command(*ros_args):
    return [sys.executable, '-m', 'wheelflat_ros.node.track_sim', '--ros-args',
            '-r', f'__ns:={NS}', '-r', f'/clock:={NS}/clock',
            '-r', f'/diagnostics:={NS}/diagnostics', *ros_args]


def node_env():
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join(p for p in (ROOT, env.get('PYTHONPATH')) if p)
    env['PYTHONUNBUFFERED'] = '1'
    return env


def run_node(*ros_args, timeout=120.0):
    return subprocess.run(node_command(*ros_args), cwd=ROOT, env=node_env(),
                          capture_output=True, text=True, timeout=timeout)


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def ros_file(body):
    """Return a parameters file for every node (``/**``: the node runs in a namespace)."""
    return "'/**':\n  ros__parameters:\n" + ''.join(f'    {line}\n' for line in body)


# -- bad start-up input: one line, non-zero exit, no traceback --------------------

BAD_STARTS = [
    (['-p', 'speed_kmh:=400.0'], ['-p speed_kmh:=400.0', "'speed_kmh'", '(0, 300] km/h']),
    (['-p', 'speed_kmh:=fast'], ["'fast'", '(0, 300] km/h']),
    (['-p', 'speed_kmh:=.nan'], ['nan', 'finite']),
    (['-p', 'n_sleepers:=41.5'], ["'n_sleepers'", 'an integer in [3, 2001]']),
    (['-p', 'instrumented_sleepers:=[40, 50]'], ['sleeper 50 does not exist']),
    (['-p', 'speed_kmh'], ["'-p speed_kmh'"]),
    (['-p', 'no_such_parameter:=1'], ["unknown parameter 'no_such_parameter'"]),
    (['--params-file', '{missing}'], ['missing.yaml', 'No such file']),
    (['--params-file', '{malformed}'], ['malformed.yaml', 'not valid YAML at line']),
    (['--params-file', '{unknown}'], ['unknown.yaml', "unknown parameter 'sped_kmh'"]),
    (['--params-file', '{inconsistent}'], ['inconsistent.yaml', "'end_position_m'",
                                           'start_position_m']),
    (['--params-file', PARAMS, '-p', 'end_position_m:=1.0', '-p', 'start_position_m:=2.0'],
     ["'end_position_m'", 'at least start_position_m']),
]


@pytest.mark.parametrize('args, words', BAD_STARTS,
                         ids=[' '.join(a).replace(ROOT, '.') for a, _ in BAD_STARTS])
def test_bad_start_up_input_is_one_line(tmp_path, args, words):
    files = {
        'missing': str(tmp_path / 'missing.yaml'),
        'malformed': write(tmp_path, 'malformed.yaml', ros_file(['speed_kmh: [1, 2'])),
        'unknown': write(tmp_path, 'unknown.yaml',
                         ros_file(['speed_kmh: 80', 'sped_kmh: 80'])),
        'inconsistent': write(tmp_path, 'inconsistent.yaml',
                              ros_file(['start_position_m: 10.0', 'end_position_m: 9.0'])),
    }
    args = [a.format(**files) for a in args]
    result = run_node(*args)
    assert result.returncode != 0
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert 'Traceback' not in result.stderr + result.stdout
    (line,) = lines
    assert line.startswith('track_sim: error: ')
    for word in words:
        assert word in line, line


class NodeProcess:
    """The node as a subprocess, its stderr collected by a thread."""

    def __init__(self, *ros_args):
        self.proc = subprocess.Popen(node_command(*ros_args), cwd=ROOT, env=node_env(),
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     text=True)
        self.lines = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        for line in self.proc.stderr:
            self.lines.append(line)

    @property
    def stderr(self):
        return ''.join(self.lines)

    def wait_for_line(self, text, timeout):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if any(text in line for line in self.lines):
                return
            if self.proc.poll() is not None:
                break
            time.sleep(0.05)
        pytest.fail(f'no {text!r} from the node; its stderr:\n{self.stderr}')

    def stop(self, sig, timeout=30.0):
        """Send ``sig``; return the seconds until the process ended."""
        sent = time.monotonic()
        self.proc.send_signal(sig)
        try:
            self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            pytest.fail(f'the node did not end within {timeout} s; stderr:\n{self.stderr}')
        took = time.monotonic() - sent
        self._reader.join(5.0)
        self.stdout = self.proc.stdout.read()
        return took

    def kill(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


def test_an_integer_in_yaml_is_fine_for_a_float(tmp_path):
    """A YAML ``80`` (an integer) for a float parameter is accepted; then stop it."""
    path = write(tmp_path, 'int.yaml', ros_file(['speed_kmh: 80', 'voided_sleepers: []']))
    node = NodeProcess('--params-file', path, *SHORT)
    try:
        node.wait_for_line('building the model', START_TIMEOUT_S)
        node.stop(signal.SIGINT)
    finally:
        node.kill()
    assert node.proc.returncode == 0, node.stderr
    assert 'error' not in node.stderr.lower(), node.stderr


# -- SIGINT / SIGTERM -------------------------------------------------------------

@pytest.fixture(scope='module')
def listener():
    context = rclpy.Context()     # a context of our own: other modules may use rclpy
    rclpy.init(context=context)
    node = Node('track_sim_process_probe', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    yield node, executor
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown(context=context)


def first_sample(listener, node, timeout):
    probe, executor = listener
    got = []
    sub = probe.create_subscription(WrenchStamped, f'{NS}/wheel/contact_force',
                                    got.append, QoSProfile(depth=100))
    deadline = time.monotonic() + timeout
    try:
        while not got and time.monotonic() < deadline and node.proc.poll() is None:
            executor.spin_once(timeout_sec=0.1)
    finally:
        probe.destroy_subscription(sub)
    if not got:
        pytest.fail(f'the node published nothing; its stderr:\n{node.stderr}')


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_signal_ends_the_node_cleanly(listener, sig):
    node = NodeProcess('--params-file', PARAMS, *SHORT)
    try:
        first_sample(listener, node, START_TIMEOUT_S)
        took = node.stop(sig)
    finally:
        node.kill()
    print(f'{signal.Signals(sig).name}: exited {took:.2f} s after the signal')
    assert node.proc.returncode == 0, node.stderr
    assert 'Traceback' not in node.stdout + node.stderr, node.stderr
    assert 'error' not in node.stderr.lower(), node.stderr


def test_signal_while_building_the_model():
    node = NodeProcess(*SHORT)
    try:
        node.wait_for_line('building the model', START_TIMEOUT_S)
        took = node.stop(signal.SIGTERM)
    finally:
        node.kill()
    print(f'SIGTERM while building the model: exited {took:.2f} s after the signal')
    assert node.proc.returncode == 0, node.stderr
    assert 'Traceback' not in node.stdout + node.stderr, node.stderr


# -- launch file ---------------------------------------------------------------------

def test_launch_file_compiles_and_uses_the_shipped_params():
    with open(LAUNCH, encoding='utf-8') as stream:
        text = stream.read()
    compile(text, LAUNCH, 'exec')
    tree = ast.parse(text)
    functions = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
    assert 'generate_launch_description' in functions
    imported = {(n.module, a.name) for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)
                for a in n.names}
    assert ('launch_ros.actions', 'Node') in imported
    assert ('ament_index_python.packages', 'get_package_share_directory') in imported
    calls = {n.func.id if isinstance(n.func, ast.Name) else n.func.attr: n
             for n in ast.walk(tree) if isinstance(n, ast.Call)}
    keywords = {k.arg: k.value for k in calls['Node'].keywords}
    assert {'package', 'executable', 'name', 'parameters'} <= set(keywords)
    assert ast.literal_eval(keywords['executable']) == 'track_sim'
    assert ast.literal_eval(keywords['name']) == 'track_sim'
    assert "PACKAGE = 'wheelflat_ros'" in text
    constants = {n.value for n in ast.walk(tree) if isinstance(n, ast.Constant)}
    assert {'config', 'params.yaml'} <= constants
