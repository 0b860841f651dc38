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

"""Soak of the ROS node track_sim: memory, threads and real-time factor over time.

A benchmark, not a test.  Starts the node as a subprocess with
``config/params.yaml`` (the defaults: real time, 2 kHz samples), in a ROS
domain and namespace of its own, consumes every topic here (sensor-data
QoS, raw), and every ``--every`` seconds samples the node's resident memory
(VmRSS) and thread count from /proc and the real-time factor it achieved
over the period (simulated time of /clock per wall second).  Prints a row
per sample, then a summary: RSS growth over the first period
(``--settle``, a third of the run by default) against the rest, and the
time the node took to exit after SIGINT.

    .venv/bin/python tools/soak_node.py                  # 30 min
    .venv/bin/python tools/soak_node.py --duration 120 --every 10
"""

import argparse
import math
import os
import signal
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
DOMAIN = 1 + (os.getpid() + 25) % 100
NS = f'/track_sim_soak_{os.getpid()}'

import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import qos_profile_sensor_data  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import Imu, JointState  # noqa: E402
from geometry_msgs.msg import WrenchStamped  # noqa: E402

PARAMS = os.path.join(ROOT, 'config', 'params.yaml')
SAMPLE_TOPICS = {'wheel/contact_force': WrenchStamped, 'axlebox/imu': Imu,
                 'track/sleepers': JointState, 'wheel/state': JointState}
START_TIMEOUT_S = 300.0


class Consumer(Node):
    """Consumes every topic (as a subscriber elsewhere would); keeps the last /clock."""

    def __init__(self, context):
        super().__init__('track_sim_soak', context=context)
        self.samples = 0
        self.last_clock = None       # (wall, ns)
        for topic, kind in SAMPLE_TOPICS.items():
            self.create_subscription(kind, f'{NS}/{topic}', self._count,
                                     qos_profile_sensor_data, raw=True)
        self.create_subscription(Clock, f'{NS}/clock', self._tick, qos_profile_sensor_data)

    def _count(self, _):
        self.samples += 1

    def _tick(self, msg):
        ns = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
        if self.last_clock is not None and ns <= self.last_clock[1]:
            raise RuntimeError(f'/clock went from {self.last_clock[1]} to {ns} ns')
        self.last_clock = (time.monotonic(), ns)


def proc_status(pid):
    """(VmRSS in kB, thread count) of a process, from /proc/<pid>/status."""
    fields = {}
    with open(f'/proc/{pid}/status') as status:
        for line in status:
            key, _, value = line.partition(':')
            fields[key] = value.split()
    return int(fields['VmRSS'][0]), int(fields['Threads'][0])


def spin_until(executor, end):
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)


def run(args):
    """Soak the node; return the list of samples and the exit time."""
    context = rclpy.Context()
    rclpy.init(args=[], context=context, domain_id=DOMAIN)   # not this script's own argv
    consumer = Consumer(context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(consumer)
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN), PYTHONPATH=os.pathsep.join(
        p for p in (ROOT, os.environ.get('PYTHONPATH')) if p))
    log = tempfile.NamedTemporaryFile('w+', prefix='soak_node_', suffix='.log', delete=False)
    command = [sys.executable, '-m', 'wheelflat_ros.node.track_sim', '--ros-args',
               '--params-file', PARAMS, '-r', f'__ns:={NS}', '-r', f'/clock:={NS}/clock',
               '-r', f'/diagnostics:={NS}/diagnostics', *args.ros_args]
    proc = subprocess.Popen(command, cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT)
    rows = []
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while consumer.last_clock is None:
            if proc.poll() is not None or time.monotonic() > deadline:
                log.seek(0)
                raise RuntimeError('the node did not start:\n' + log.read()[-3000:])
            executor.spin_once(timeout_sec=0.1)
        began = time.monotonic()
        wall0, ns0 = consumer.last_clock
        print(f'# track_sim soak: {args.duration:g} s, a sample every {args.every:g} s, '
              f'ROS_DOMAIN_ID {DOMAIN}, node pid {proc.pid}, log {log.name}', flush=True)
        print('| t [s] | RSS [kB] | threads | achieved rtf (period) | samples/s received |')
        print('| --- | --- | --- | --- | --- |', flush=True)
        received0 = consumer.samples
        while time.monotonic() - began < args.duration:
            spin_until(executor, min(began + args.duration, time.monotonic() + args.every))
            if proc.poll() is not None:
                raise RuntimeError(f'the node ended with {proc.returncode}')
            rss, threads = proc_status(proc.pid)
            wall1, ns1 = consumer.last_clock
            rtf = (ns1 - ns0) * 1e-9 / (wall1 - wall0) if wall1 > wall0 else math.nan
            now = time.monotonic()
            received = (consumer.samples - received0) / 4.0 / max(now - began - (
                rows[-1]['t'] if rows else 0.0), 1e-9)
            received0 = consumer.samples
            rows.append({'t': now - began, 'rss': rss, 'threads': threads, 'rtf': rtf})
            print(f"| {rows[-1]['t']:.0f} | {rss} | {threads} | {rtf:.3f} | {received:.0f} |",
                  flush=True)
            wall0, ns0 = wall1, ns1
    finally:
        exit_s = math.nan
        if proc.poll() is None:
            sent = time.monotonic()
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(10)
                exit_s = time.monotonic() - sent
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        executor.shutdown()
        consumer.destroy_node()
        rclpy.try_shutdown(context=context)
    return rows, exit_s, proc.returncode


def summary(rows, settle, exit_s, status):
    """Return the lines of the summary: RSS growth in the first period and after it."""
    if len(rows) < 2:
        return ['too short for a summary']
    first = [r for r in rows if r['t'] <= settle] or rows[:1]
    rest = [r for r in rows if r['t'] > settle]
    rtfs = [r['rtf'] for r in rows if math.isfinite(r['rtf'])]
    lines = [
        f"RSS {rows[0]['rss']} kB at {rows[0]['t']:.0f} s, {rows[-1]['rss']} kB at "
        f"{rows[-1]['t']:.0f} s ({rows[-1]['rss'] / 1024:.1f} MB)",
        f"first period ({rows[0]['t']:.0f} s to {first[-1]['t']:.0f} s): RSS "
        f"{first[-1]['rss'] - rows[0]['rss']:+d} kB",
    ]
    if rest:
        per_min = (rest[-1]['rss'] - first[-1]['rss']) / max(
            rest[-1]['t'] - first[-1]['t'], 1e-9) * 60.0
        lines.append(f"rest ({first[-1]['t']:.0f} s to {rest[-1]['t']:.0f} s): RSS "
                     f"{rest[-1]['rss'] - first[-1]['rss']:+d} kB ({per_min:+.1f} kB/min), "
                     f"peak {max(r['rss'] for r in rows)} kB")
    lines.append(f"threads {min(r['threads'] for r in rows)}..{max(r['threads'] for r in rows)}"
                 f'; achieved real-time factor per period {min(rtfs):.3f}..{max(rtfs):.3f}, '
                 f'mean {sum(rtfs) / len(rtfs):.3f}')
    lines.append(f'exit after SIGINT: {exit_s:.2f} s, status {status}')
    return lines


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--duration', type=float, default=1800.0,
                        help='wall seconds to run the node (default 1800: 30 min)')
    parser.add_argument('--every', type=float, default=60.0,
                        help='wall seconds between samples (default 60)')
    parser.add_argument('--settle', type=float, default=None,
                        help='length of the first period of the summary (default a third)')
    parser.add_argument('ros_args', nargs='*',
                        help='more --ros-args for the node, e.g. -p sample_rate_hz:=5000')
    args = parser.parse_args(argv)
    if not (args.duration > 0 and args.every > 0):
        parser.error('--duration and --every must be positive')
    rows, exit_s, status = run(args)
    print()
    for line in summary(rows, args.settle if args.settle else args.duration / 3.0,
                        exit_s, status):
        print(line)
    return 0 if status == 0 else 1


if __name__ == '__main__':
    sys.exit(main())
