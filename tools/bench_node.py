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

"""Bench of the ROS node track_sim: the real-time factor it holds (``make bench-node``).

Starts the node as a subprocess (``python -m wheelflat_ros.node.track_sim``
with ``config/params.yaml``), subscribes here to every topic it publishes
(sensor-data QoS, as a consumer would; the sample topics raw, without
deserialising), and measures over a window of wall time (20 s by default,
after a warm-up) the achieved real-time factor (simulated time of /clock
per wall second), the node's own /diagnostics (solver us/step, solver
real-time factor) and the messages received per second on every topic.

Then it searches the highest ``sample_rate_hz`` that still holds
``real_time_factor`` 1.0: rising rates until one fails, then one bisection.
While the solver alone cannot hold 1.0 with the defaults (it reports its
own real-time factor), the search runs on a lighter scenario (``--light``,
by default a 100 us time step and the Hertz contact) so that what it finds
is the limit of the publishing side.  Prints a table; writes nothing.
"""

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
os.environ['ROS_DOMAIN_ID'] = str(1 + (os.getpid() + 50) % 100)
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
# A namespace of its own (with /clock and /diagnostics remapped into it)
# keeps other nodes on the same domain out of the figures.
NS = f'/track_sim_bench_{os.getpid()}'

import rclpy  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import qos_profile_sensor_data, QoSProfile  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import Imu, JointState  # noqa: E402

PARAMS = os.path.join(ROOT, 'config', 'params.yaml')
SAMPLE_TOPICS = {'wheel/contact_force': WrenchStamped, 'axlebox/imu': Imu,
                 'track/sleepers': JointState, 'wheel/state': JointState}
HELD = 0.98         # achieved / target counted as holding the target
START_TIMEOUT_S = 300.0


class Consumer(Node):
    """Counts the messages of every topic; keeps /clock and /diagnostics."""

    def __init__(self):
        super().__init__('track_sim_bench')
        self.counts = {topic: 0 for topic in SAMPLE_TOPICS}
        self.clock = []          # (wall, simulated ns)
        self.diagnostics = []
        for topic, kind in SAMPLE_TOPICS.items():
            self.create_subscription(kind, f'{NS}/{topic}', self._counter(topic),
                                     qos_profile_sensor_data, raw=True)
        self.create_subscription(Clock, f'{NS}/clock', self._tick, qos_profile_sensor_data)
        self.create_subscription(DiagnosticArray, f'{NS}/diagnostics', self._diag,
                                 QoSProfile(depth=10))

    def _counter(self, topic):
        def count(_):
            self.counts[topic] += 1
        return count

    def _tick(self, msg):
        self.clock.append((time.monotonic(), msg.clock.sec * 1_000_000_000
                           + msg.clock.nanosec))

    def _diag(self, msg):
        values = {kv.key: kv.value for kv in msg.status[0].values}
        self.diagnostics.append((time.monotonic(), values))


def spin_for(node, seconds):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)


def measure(consumer, overrides, duration, warmup, log_dir):
    """Run the node with ``overrides`` and measure one window; returns a dict."""
    args = [sys.executable, '-m', 'wheelflat_ros.node.track_sim', '--ros-args',
            '--params-file', PARAMS, '-r', f'__ns:={NS}', '-r', f'/clock:={NS}/clock',
            '-r', f'/diagnostics:={NS}/diagnostics']
    for name, value in overrides.items():
        args += ['-p', f'{name}:={value}']
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        p for p in (ROOT, os.environ.get('PYTHONPATH')) if p))
    log_path = os.path.join(log_dir, 'node.log')
    with open(log_path, 'w') as log:
        proc = subprocess.Popen(args, cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT)
    try:
        consumer.clock.clear()
        deadline = time.monotonic() + START_TIMEOUT_S
        while not consumer.clock:
            if proc.poll() is not None or time.monotonic() > deadline:
                with open(log_path) as log:
                    raise RuntimeError('the node did not start:\n' + log.read()[-3000:])
            rclpy.spin_once(consumer, timeout_sec=0.1)
        spin_for(consumer, warmup)
        counts0 = dict(consumer.counts)
        wall0, sim0 = consumer.clock[-1]
        diag0 = len(consumer.diagnostics)
        spin_for(consumer, duration)
        wall1, sim1 = consumer.clock[-1]
        counts1 = dict(consumer.counts)
        diags = [values for _, values in consumer.diagnostics[diag0:]]
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    window = wall1 - wall0
    sim_s = (sim1 - sim0) * 1e-9

    def mean(key):
        numbers = [float(d[key]) for d in diags if d.get(key) not in (None, 'nan')]
        return sum(numbers) / len(numbers) if numbers else float('nan')
    rate = float(diags[-1]['sample_rate_hz']) if diags else float('nan')
    received = {t: (counts1[t] - counts0[t]) / window for t in SAMPLE_TOPICS}
    expected = rate * sim_s / window
    return {
        'achieved': sim_s / window,
        'node_achieved': mean('real_time_factor_achieved'),
        'us_per_step': mean('solver_us_per_step'),
        'solver_rtf': mean('solver_real_time_factor'),
        'rate_hz': rate,
        'received_per_s': min(received.values()),
        'received_share': min(received.values()) / expected if expected > 0 else float('nan'),
        'target': float(overrides.get('real_time_factor', 1.0)),
        'time_step_s': mean('time_step_us') * 1e-6,
    }


def held(result):
    return result['achieved'] >= HELD * result['target']


def row(label, rate, r):
    return (f"| {label} | {rate:g} | {r['target']:g} | {r['achieved']:.3f} | "
            f"{r['node_achieved']:.3f} | {r['us_per_step']:.1f} | {r['solver_rtf']:.2f} | "
            f"{r['received_per_s']:.0f} ({100 * r['received_share']:.0f} %) | "
            f"{'yes' if held(r) else 'no'} |")


def parse_light(text):
    out = {}
    for item in text.split():
        name, _, value = item.partition(':=')
        out[name] = value
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--duration', type=float, default=20.0,
                        help='wall seconds measured per run (default 20)')
    parser.add_argument('--warmup', type=float, default=3.0,
                        help='wall seconds skipped after the first /clock (default 3)')
    parser.add_argument('--rates', default='1000,2000,5000,10000,25000,50000',
                        help='sample rates tried, rising (Hz, comma-separated)')
    parser.add_argument('--light', default='time_step_s:=0.0001 contact_model:=hertz',
                        help='parameters of the lighter scenario for the rate search '
                             'when the solver cannot hold 1.0 with the defaults')
    args = parser.parse_args(argv)

    rclpy.init()
    consumer = Consumer()
    rows = []
    log_dir = tempfile.mkdtemp(prefix='bench_node_')

    def run(label, overrides):
        result = measure(consumer, overrides, args.duration, args.warmup, log_dir)
        rows.append(row(label, float(overrides.get('sample_rate_hz', 2000.0)), result))
        print(rows[-1], flush=True)
        return result

    print(f'# track_sim bench: {args.duration:g} s windows, ROS_DOMAIN_ID '
          f"{os.environ['ROS_DOMAIN_ID']}, {os.cpu_count()} cores", flush=True)
    print('| scenario | sample_rate_hz | target rtf | achieved rtf (/clock) | achieved '
          '(node) | solver us/step | solver rtf | msgs/s per topic (share) | held |')
    print('| --- | --- | --- | --- | --- | --- | --- | --- | --- |', flush=True)
    try:
        base = run('defaults', {'real_time_factor': 1.0})
        run('defaults, as fast as possible', {'real_time_factor': 0.0})
        scenario, extra = 'defaults', {}
        if not held(base) and base['solver_rtf'] < 1.0:
            scenario, extra = f'light ({args.light})', parse_light(args.light)
        limit = 1.0 / float(extra.get('time_step_s', base['time_step_s']))
        rates = [r for r in (float(x) for x in args.rates.split(',')) if r <= limit]
        best = fail = None
        for rate in rates:
            result = run(scenario, dict(extra, real_time_factor=1.0, sample_rate_hz=rate))
            if not held(result):
                fail = rate
                break
            best = rate
        if best is not None and fail is not None:
            mid = round((best + fail) / 2.0, -2)
            if best < mid < fail:
                result = run(scenario, dict(extra, real_time_factor=1.0, sample_rate_hz=mid))
                best = mid if held(result) else best
        print()
        if best is None:
            print(f'No sample rate held real_time_factor 1.0 ({scenario}).')
        else:
            more = ' (the highest tried)' if fail is None else ''
            print(f'Highest sample_rate_hz holding real_time_factor 1.0 ({scenario}): '
                  f'{best:g} Hz{more}.')
        if scenario != 'defaults':
            print(f"With the defaults the solver alone reaches a real-time factor of "
                  f"{base['solver_rtf']:.2f} ({base['us_per_step']:.1f} us per "
                  f"{base['time_step_s'] * 1e6:g} us step), so no sample rate holds 1.0 "
                  'there yet.')
    finally:
        consumer.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
