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
real-time factor) and the messages received per second on every topic, and
how long the node takes to exit after SIGINT.

Every run has a ROS domain and a namespace of its own (a fresh
``ROS_DOMAIN_ID``, shared by the node and this process's consumer only), so
that no other node, not even the previous run's, can mix into its figures.
A nonsensical figure (a /clock that goes backwards, a negative or NaN
real-time factor, a node that does not exit with 0) ends the bench with
status 1 and a message instead of a row.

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

import itertools
import math

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
#: Runs take the domains from here on, one each (1..100).
FIRST_DOMAIN = (os.getpid() + 50) % 100
RUNS = itertools.count()

import rclpy  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import qos_profile_sensor_data, QoSProfile  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import Imu, JointState  # noqa: E402

PARAMS = os.path.join(ROOT, 'config', 'params.yaml')
SAMPLE_TOPICS = {'wheel/contact_force': WrenchStamped, 'axlebox/imu': Imu,
                 'track/sleepers': JointState, 'wheel/state': JointState}
HELD = 0.98         # achieved / target counted as holding the target
START_TIMEOUT_S = 300.0


class BenchError(RuntimeError):
    """A figure that cannot be right: the bench stops instead of printing it."""


class Consumer(Node):
    """Counts the messages of every topic; keeps /clock and /diagnostics."""

    def __init__(self, context, ns):
        super().__init__('track_sim_bench', context=context)
        self.counts = {topic: 0 for topic in SAMPLE_TOPICS}
        self.clock = []          # (wall, simulated ns)
        self.diagnostics = []
        for topic, kind in SAMPLE_TOPICS.items():
            self.create_subscription(kind, f'{ns}/{topic}', self._counter(topic),
                                     qos_profile_sensor_data, raw=True)
        self.create_subscription(Clock, f'{ns}/clock', self._tick, qos_profile_sensor_data)
        self.create_subscription(DiagnosticArray, f'{ns}/diagnostics', self._diag,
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


def spin_for(executor, seconds):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)


def node_command(ns, overrides):
    args = [sys.executable, '-m', 'wheelflat_ros.node.track_sim', '--ros-args',
            '--params-file', PARAMS, '-r', f'__ns:={ns}', '-r', f'/clock:={ns}/clock',
            '-r', f'/diagnostics:={ns}/diagnostics']
    for name, value in overrides.items():
        args += ['-p', f'{name}:={value}']
    return args


def stop_node(proc, log_path):
    """SIGINT the node; return the seconds until it exited (BenchError unless status 0)."""
    sent = time.monotonic()
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        raise BenchError('the node did not exit within 10 s of SIGINT') from None
    took = time.monotonic() - sent
    if proc.returncode != 0:
        with open(log_path) as log:
            raise BenchError(f'the node exited with {proc.returncode} after SIGINT:\n'
                             + log.read()[-2000:])
    return took


def check_clock(clock, label):
    """Raise BenchError for a /clock that is not strictly increasing."""
    for (_, a), (_, b) in zip(clock, clock[1:]):
        if b <= a:
            raise BenchError(f'{label}: /clock went from {a} ns to {b} ns: not '
                             'monotonic, the figures would be meaningless')


def measure(overrides, duration, warmup, log_dir, label='run'):
    """Run the node with ``overrides`` and measure one window; returns a dict.

    The node and the consumer share a ROS domain of their own for this run.
    """
    run = next(RUNS)
    domain = 1 + (FIRST_DOMAIN + run) % 100
    ns = f'/track_sim_bench_{os.getpid()}_{run}'
    context = rclpy.Context()
    rclpy.init(args=[], context=context, domain_id=domain)   # not this script's own argv
    consumer = Consumer(context, ns)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(consumer)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), PYTHONPATH=os.pathsep.join(
        p for p in (ROOT, os.environ.get('PYTHONPATH')) if p))
    log_path = os.path.join(log_dir, f'node_{run}.log')
    with open(log_path, 'w') as log:
        proc = subprocess.Popen(node_command(ns, overrides), cwd=ROOT, env=env, stdout=log,
                                stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while not consumer.clock:
            if proc.poll() is not None or time.monotonic() > deadline:
                with open(log_path) as log:
                    raise BenchError('the node did not start:\n' + log.read()[-3000:])
            executor.spin_once(timeout_sec=0.1)
        spin_for(executor, warmup)
        counts0 = dict(consumer.counts)
        wall0, sim0 = consumer.clock[-1]
        diag0 = len(consumer.diagnostics)
        spin_for(executor, duration)
        wall1, sim1 = consumer.clock[-1]
        counts1 = dict(consumer.counts)
        diags = [values for _, values in consumer.diagnostics[diag0:]]
        check_clock(consumer.clock, label)
    finally:
        exit_s = stop_node(proc, log_path) if proc.poll() is None else float('nan')
        executor.shutdown()
        consumer.destroy_node()
        rclpy.try_shutdown(context=context)
    window = wall1 - wall0
    sim_s = (sim1 - sim0) * 1e-9
    achieved = sim_s / window if window > 0 else float('nan')
    if not math.isfinite(achieved) or achieved <= 0.0:
        raise BenchError(f'{label}: achieved real-time factor {achieved!r} from /clock '
                         f'({sim_s!r} s simulated in {window!r} s): nonsensical')

    def mean(key):
        numbers = [float(d[key]) for d in diags if d.get(key) not in (None, 'nan')]
        return sum(numbers) / len(numbers) if numbers else float('nan')
    rate = float(diags[-1]['sample_rate_hz']) if diags else float('nan')
    received = {t: (counts1[t] - counts0[t]) / window for t in SAMPLE_TOPICS}
    expected = rate * sim_s / window
    return {
        'achieved': achieved,
        'node_achieved': mean('real_time_factor_achieved'),
        'us_per_step': mean('solver_us_per_step'),
        'solver_rtf': mean('solver_real_time_factor'),
        'rate_hz': rate,
        'received_per_s': min(received.values()),
        'received_share': min(received.values()) / expected if expected > 0 else float('nan'),
        'target': float(overrides.get('real_time_factor', 1.0)),
        'time_step_s': mean('time_step_us') * 1e-6,
        'exit_s': exit_s,
        'domain': domain,
    }


def held(result):
    return result['achieved'] >= HELD * result['target']


def row(label, rate, r):
    return (f"| {label} | {rate:g} | {r['target']:g} | {r['achieved']:.3f} | "
            f"{r['node_achieved']:.3f} | {r['us_per_step']:.1f} | {r['solver_rtf']:.2f} | "
            f"{r['received_per_s']:.0f} ({100 * r['received_share']:.0f} %) | "
            f"{'yes' if held(r) else 'no'} | {r['exit_s']:.2f} |")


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
    parser.add_argument('--base', default='',
                        help="parameters of every run, e.g. 'vehicle_model:=wagon'")
    parser.add_argument('--light', default='time_step_s:=0.0001 contact_model:=hertz',
                        help='parameters of the lighter scenario for the rate search '
                             'when the solver cannot hold 1.0 with the defaults')
    args = parser.parse_args(argv)

    rows = []
    log_dir = tempfile.mkdtemp(prefix='bench_node_')

    base_overrides = parse_light(args.base)

    def run(label, overrides):
        overrides = dict(base_overrides, **overrides)
        if base_overrides:
            label = f'{label} ({args.base})'
        result = measure(overrides, args.duration, args.warmup, log_dir,
                         f"{label} at {overrides.get('sample_rate_hz', 2000.0):g} Hz")
        rows.append(row(label, float(overrides.get('sample_rate_hz', 2000.0)), result))
        print(rows[-1], flush=True)
        return result

    print(f'# track_sim bench: {args.duration:g} s windows, a ROS domain of its own per run '
          f'(from {1 + FIRST_DOMAIN}), {os.cpu_count()} cores', flush=True)
    print('| scenario | sample_rate_hz | target rtf | achieved rtf (/clock) | achieved '
          '(node) | solver us/step | solver rtf | msgs/s per topic (share) | held | '
          'exit after SIGINT [s] |')
    print('| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |', flush=True)
    try:
        base = run('defaults', {'real_time_factor': 1.0})
        run('defaults, as fast as possible', {'real_time_factor': 0.0})
        scenario, extra = 'defaults', {}
        if not held(base) and base['solver_rtf'] < 1.0:
            scenario, extra = f'light ({args.light})', parse_light(args.light)
        limit = 1.0 / float(extra.get('time_step_s', base['time_step_s']))
        rates = [r for r in (float(x) for x in args.rates.split(',') if x) if r <= limit]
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
        if not rates:
            print('No sample rate search (--rates is empty).')
        elif best is None:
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
    except BenchError as exc:
        print(f'bench_node: error: {exc}', file=sys.stderr)
        return 1
    exits = [float(r.rsplit('|', 2)[-2]) for r in rows]
    print(f'Exit after SIGINT: {min(exits):.2f} to {max(exits):.2f} s over {len(exits)} runs.')
    return 0


if __name__ == '__main__':
    sys.exit(main())
