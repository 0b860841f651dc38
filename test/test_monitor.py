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

"""``wheelflat-sim monitor``: its drawing alone, and in a real terminal (tmux) beside a node."""

import os
import pathlib
import shutil
import signal
import subprocess
import sys

import pytest

from harness import child_env, wait_for

from wheelflat_ros.node import monitor

ROOT = pathlib.Path(__file__).resolve().parents[1]
NS = f'/wheelflat_monitor_test_{os.getpid()}'
#: Short passages (40 mm of track), so that passage lines come every second or so.
SHORT = ['-p', 'start_position_m:=5.435', '-p', 'end_position_m:=5.475']
#: The first start may compile the numba kernels.
START_TIMEOUT_S = 300.0


def test_a_sparkline_column_is_the_largest_value_it_covers():
    # An impact one sample long must show however narrow the line.
    assert monitor.sparkline([0, 0, 10, 0, 0, 0], 3, 0.0, 10.0) == '▁█▁'
    assert monitor.sparkline([5.0] * 4, 8, 0.0, 10.0) == '▅▅▅▅'      # fewer values than columns
    assert monitor.sparkline([1.0, 2.0], 2, 2.0, 2.0) == '▁▁'         # no span: the lowest level
    assert monitor.sparkline([], 5, 0.0, 1.0) == ''


def test_the_view_shows_what_arrived():
    view = monitor.MonitorView('/site_a/', sample_rate_hz=10.0)
    from rich.console import Console
    console = Console(width=100, record=True, file=open(os.devnull, 'w'))
    console.print(view.render(100))
    assert "no track_sim node found in namespace '/site_a'" in console.export_text()
    view.found = True
    for force in (100e3, 100e3, 431.6e3, 99e3):
        view.add_contact(force)
    view.add_sleepers(['sleeper_27', 'sleeper_28', 'sleeper_29'], [1e3, 55e3, 2e3])
    view.passage_line = 'passage 3: 100 km/h, chord flat 100 mm; ...'
    view.diagnostics = {'real_time_factor_achieved': '0.98765', 'passage_index': '3'}
    view.parameters = {'speed_kmh': 100.0, 'vehicle_model': 'quarter'}
    console = Console(width=100, record=True, file=open(os.devnull, 'w'))
    console.print(view.render(100))
    text = console.export_text()
    assert 'real-time factor 0.988' in text and 'passage 3 ' in text
    assert '99.0 kN (max 431.6)' in text
    assert 'pad sleeper_28' in text and '55.0 kN' in text
    assert 'passage 3: 100 km/h, chord flat 100 mm' in text
    assert 'vehicle_model=quarter' in text and 'speed_kmh=100' in text
    assert 'no site report yet' in text
    view.report_lines = ['passage 3, axle 1: peak 354.4 kN (truth 537.9), nominal 99.4 kN']
    console = Console(width=100, record=True, file=open(os.devnull, 'w'))
    console.print(view.render(100))
    assert 'passage 3, axle 1: peak 354.4 kN (truth 537.9)' in console.export_text()


def full_view(axles=1):
    """Return a view with everything a running node gives (a wagon's report if ``axles`` 4)."""
    view = monitor.MonitorView('/', sample_rate_hz=2000.0)
    view.found = True
    for k in range(8000):              # 4 s at 2 kHz, an impact every 0.11 s
        force = 1234.5e3 if k % 224 == 100 else 100e3 + 10.0 * (k % 7)
        view.add_contact(force)
        view.add_sleepers([f'sleeper_{j}' for j in range(27, 37)],
                          [force / 3 if j == 5 else 0.0 for j in range(10)])
    view.diagnostics = {'real_time_factor_achieved': '0.99912', 'real_time_factor_target': '1',
                        'solver_real_time_factor': '1.2634', 'passage_index': '155',
                        'sample_rate_hz': '2000.0'}
    view.level, view.message = 'OK', 'holding real-time factor 1'
    view.passage_line = (
        'passage 152: 100 km/h, chord flat 100 mm on axle 1, 60 mm on axle 3; peak contact '
        'force 518.2 kN on axle 1 at x 7.004 m (largest of the 2000 Hz samples); contact '
        'lost 7.5 ms (axle 1), 2.5 ms (axle 3); site report WARN (peak load 365.9 kN on '
        'axle 1, ratio 3.67); real-time factor 1.00 (3 passages since the last line not shown)')
    view.report_lines = [f'passage 155, axle {k}: peak 365.9 kN (truth 510.4), nominal 99.7 kN, '
                         'ratio 3.67, 100.0 km/h, WARN' for k in range(1, axles + 1)]
    view.parameters = {'vehicle_model': 'wagon' if axles > 1 else 'quarter',
                       'speed_kmh': 100.0, 'flat_shape': 'chord', 'flat_length_mm': 100.0,
                       'axle_flat_lengths_mm': [100.0, 0.0, 60.0, 0.0] if axles > 1 else [],
                       'contact_model': 'distributed', 'sensor_model': 'ideal',
                       'time_step_s': 5e-05, 'sample_rate_hz': 2000.0,
                       'real_time_factor': 1.0, 'n_sleepers': 41,
                       'instrumented_sleepers': list(range(27, 37))}
    return view


@pytest.mark.parametrize('axles', [1, 4], ids=['quarter', 'wagon'])
def test_the_view_fits_a_standard_terminal(axles):
    """At 80x24 every section is there, nothing is cut, the sparklines use the width."""
    from rich.console import Console
    console = Console(width=80, height=24, record=True, file=open(os.devnull, 'w'))
    console.print(full_view(axles).render(console.width))
    text = console.export_text()
    lines = text.rstrip('\n').splitlines()
    assert len(lines) <= 24, text
    assert '...' not in text and '…' not in text, text
    assert all(len(line) <= 80 for line in lines)
    assert 'wheelflat_ros monitor: /track_sim' in lines[0]
    for words in ('real-time factor 0.999 (target 1, solver alone 1.26)', 'passage 155',
                  'holding real-time factor 1', 'contact force', 'pad sleeper_32',
                  '(max 1234.5)', '(max 411.5)', 'passage 152: 100 km/h',
                  'not shown)', 'site report passage 155, axle 1: peak 365.9 kN',
                  f'axle {axles}: peak', 'instrumented_sleepers=27..36', 'q quits'):
        assert words in text, (words, text)
    spark = next(line for line in lines if line.startswith('contact force'))
    columns = sum(spark.count(block) for block in monitor.BLOCKS)
    assert columns >= 35, spark              # not 26 saturated columns
    assert spark.count('█') < columns / 4, spark   # the impacts stand out, each column 10 ms


def test_the_samples_are_read_from_their_cdr_bytes():
    """The monitor reads force.z and one pad force straight from the serialised messages."""
    pytest.importorskip('rclpy')
    from geometry_msgs.msg import WrenchStamped
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    for frame in ('', 'a', 'track', 'rail_frame_x'):
        msg = WrenchStamped()
        msg.header.frame_id = frame
        msg.wrench.force.x, msg.wrench.force.z = 1.5, 123456.75
        assert monitor.wrench_force_z(serialize_message(msg)) == 123456.75
    msg = JointState()
    msg.header.frame_id = 'track'
    msg.name = [f'sleeper_{j}' for j in range(27, 37)]
    msg.position, msg.velocity = [0.1 * j for j in range(10)], [0.2] * 10
    msg.effort = [1000.0 * j for j in range(10)]
    raw = serialize_message(msg)
    assert monitor.joint_count(raw) == 10
    assert monitor.joint_efforts(raw, 5) == ('sleeper_32', 5000.0)
    msg.name, msg.position, msg.velocity, msg.effort = ['a', 'bb', 'ccc'], [], [], [1.0, 2.0, 3.0]
    assert monitor.joint_efforts(serialize_message(msg), 1) == ('bb', 2.0)


def _env():
    return child_env()


def test_no_node_is_one_line_and_status_1():
    out = subprocess.run([sys.executable, '-m', 'wheelflat_ros.commands', 'monitor', '--namespace',
                          '/nobody_here', '--wait', '1'], cwd=ROOT, env=_env(),
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 1, out.stderr
    assert out.stderr.count('\n') == 1
    assert "no track_sim node in namespace '/nobody_here' after 1 s" in out.stderr


@pytest.mark.parametrize('args, words', [
    (['--namespace', 'two words'], "--namespace: got 'two words', allowed a ROS namespace"),
    (['--wait', '-1'], "--wait: got '-1', allowed a finite number of seconds >= 0"),
    (['--wait', 'nan'], "--wait: got 'nan', allowed a finite number of seconds >= 0"),
], ids=['namespace', 'negative-wait', 'nan-wait'])
def test_bad_options_are_one_line_usage_errors(args, words):
    out = subprocess.run([sys.executable, '-m', 'wheelflat_ros.commands', 'monitor', *args],
                         cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=120)
    assert out.returncode == 2
    assert out.stderr.count('\n') == 1 and words in out.stderr


@pytest.fixture(scope='module')
def node():
    proc = subprocess.Popen([sys.executable, '-m', 'wheelflat_ros.node.track_sim', '--ros-args',
                             '-r', f'__ns:={NS}', *SHORT], cwd=ROOT, env=_env(),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    yield proc
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(30)
    except subprocess.TimeoutExpired:
        proc.kill()


class Terminal:
    """A tmux session of its own (its own server socket) running one command."""

    def __init__(self, tmp_path, command):
        self.socket = f'wheelflat_test_{os.getpid()}_{id(self)}'
        self.status = tmp_path / 'status'
        script = f'{command}; echo $? > {self.status}; sleep 60'
        subprocess.run(['tmux', '-L', self.socket, '-f', '/dev/null', 'new-session', '-d',
                        '-x', '80', '-y', '24', script], env=_env(), check=True, cwd=ROOT)

    def screen(self):
        return subprocess.run(['tmux', '-L', self.socket, 'capture-pane', '-p'],
                              capture_output=True, text=True).stdout

    def keys(self, *keys):
        subprocess.run(['tmux', '-L', self.socket, 'send-keys', *keys], check=True)

    def wait_for_screen(self, words, timeout):
        def shown():
            screen = self.screen()
            return screen if all(w in screen for w in words) else ''
        return wait_for(shown, timeout, lambda: f'the screen to show {words}:\n{self.screen()}',
                        interval=0.2)

    def wait_for_status(self, timeout=30.0):
        def status():
            return self.status.exists() and self.status.read_text().strip()
        wait_for(status, timeout, lambda: f'the monitor to quit; its screen:\n{self.screen()}',
                 interval=0.1)
        return int(self.status.read_text())

    def close(self):
        subprocess.run(['tmux', '-L', self.socket, 'kill-server'], capture_output=True)


@pytest.mark.skipif(shutil.which('tmux') is None, reason='needs tmux')
@pytest.mark.parametrize('quit_keys', [('q',), ('C-c',)], ids=['q', 'Ctrl-C'])
def test_the_monitor_in_a_terminal_beside_a_node(node, tmp_path, quit_keys):
    terminal = Terminal(tmp_path, f'{sys.executable} -m wheelflat_ros.commands monitor '
                                  f'--namespace {NS} --wait 0')
    try:
        screen = terminal.wait_for_screen(
            [f'wheelflat_ros monitor: {NS}/track_sim', 'contact force ', ' kN (max ',
             'pad sleeper_', 'peak contact force', 'vehicle_model=quarter',
             'real-time factor ', 'site report '], START_TIMEOUT_S)
        assert 'Traceback' not in screen
        assert '...' not in screen and '…' not in screen, screen     # 80x24: nothing cut
        terminal.keys(*quit_keys)
        assert terminal.wait_for_status() == 0
        assert 'Traceback' not in terminal.screen()
    finally:
        terminal.close()


def test_a_train_s_report_shows_the_train_and_its_worst_wheels():
    """A train's report: its own status, then its wheels by level and peak, the rest counted."""
    from types import SimpleNamespace
    from wheelflat_ros.node.monitor import report_lines, TRAIN_WHEELS_SHOWN

    def status(level, message, **values):
        kvs = [SimpleNamespace(key=k, value=str(v)) for k, v in values.items()]
        return SimpleNamespace(level=bytes([level]), message=message, values=kvs)
    wheels = [status(0, f'car {k // 4 + 1} axle {k % 4 + 1}', train=3, peak_load_kN=100 + k)
              for k in range(12)]
    wheels[5] = status(1, 'car 2 axle 2: WARN', train=3, peak_load_kN=360.0)
    lines = report_lines([status(1, 'train 3: 3 cars, worst WARN', train=3)] + wheels)
    assert lines[0] == 'train 3: 3 cars, worst WARN'
    assert lines[1] == 'car 2 axle 2: WARN'                    # the worst level first
    assert lines[2:1 + TRAIN_WHEELS_SHOWN] == ['car 3 axle 4', 'car 3 axle 3', 'car 3 axle 2']
    assert lines[-1] == f'(and {12 - TRAIN_WHEELS_SHOWN} more wheels)'
    passage = report_lines([status(0, 'axle 1: peak 120 kN', passage=7)])
    assert passage == ['passage 7, axle 1: peak 120 kN']
