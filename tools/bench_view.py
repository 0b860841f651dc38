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

"""Bench of ``wheelflat-sim view``: bridge CPU per 1000 messages, the node's real-time factor.

Starts the node (``config/params.yaml``, real_time_factor 1) on a DDS
domain of its own, measures over a window (20 s by default, after a
warm-up) the node's achieved real-time factor (its /diagnostics) and CPU
alone; then starts the bridge (``wheelflat-sim view --port 0``) and one
client (test/foxglove_client/client.js, ``--count``: every channel
subscribed, the messages counted, not decoded) and measures, over the same
window, the bridge's CPU (user + system, from /proc), the messages the
client received, and again the node's real-time factor and CPU.  Prints a
table (docs/PERFORMANCE.md, "The Foxglove bridge"); writes nothing.  Needs
``npm ci`` in test/foxglove_client (``make venv`` does it).
"""

import argparse
import json
import os
import signal
import subprocess
import sys
import threading
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ['ROS_DOMAIN_ID'] = str(101 + os.getpid() % 50)
CLIENT = os.path.join(ROOT, 'test', 'foxglove_client', 'client.js')

import rclpy  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402


def cpu_s(pid: int) -> float:
    """Return the user + system CPU seconds of process ``pid`` (its threads included)."""
    with open(f'/proc/{pid}/stat', encoding='ascii') as stream:
        fields = stream.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


class Factors:
    """The node's ``real_time_factor_achieved`` from /diagnostics, as they come."""

    def __init__(self):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('bench_view', context=self.context)
        self.values = []
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._take, 10)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def _take(self, msg):
        for status in msg.status:
            for kv in status.values:
                if kv.key == 'real_time_factor_achieved':
                    self.values.append((time.monotonic(), float(kv.value)))

    def mean_since(self, t0: float) -> float:
        """Return the mean of the factors received since monotonic time ``t0``."""
        chosen = [v for t, v in self.values if t >= t0]
        return sum(chosen) / len(chosen) if chosen else float('nan')

    def close(self):
        """Stop the executor and ROS."""
        self.executor.shutdown(timeout_sec=1.0)
        self.thread.join(5.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def start(argv):
    """Start ``argv`` from the tree, this tree's package first on its path."""
    env = dict(os.environ, PYTHONPATH=ROOT, PYTHONUNBUFFERED='1')
    return subprocess.Popen(argv, cwd=ROOT, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def main() -> int:
    """Measure the node alone, then with the bridge and one client; print the table."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--duration', type=float, default=20.0, help='window, wall seconds')
    parser.add_argument('--warmup', type=float, default=5.0, help='seconds before a window')
    args = parser.parse_args()
    factors = Factors()
    node = start([sys.executable, '-m', 'wheelflat_ros.node.track_sim', '--ros-args',
                  '--params-file', 'config/params.yaml', '-p', 'real_time_factor:=1.0'])
    bridge = client = None
    rows = []
    try:
        while not factors.values:
            if node.poll() is not None:
                raise SystemExit(f'the node ended: {node.stderr.read()}')
            time.sleep(0.5)
        time.sleep(args.warmup)
        t0, c0 = time.monotonic(), cpu_s(node.pid)
        time.sleep(args.duration)
        rows.append(('node alone', factors.mean_since(t0),
                     (cpu_s(node.pid) - c0) / (time.monotonic() - t0), None, None))
        bridge = start([sys.executable, '-m', 'wheelflat_ros.commands', 'view', '--port', '0'])
        line = bridge.stderr.readline()
        url = line.split(' at ', 1)[1].split()[0]
        client = subprocess.Popen(['node', CLIENT, url, '--subscribe', 'all', '--count',
                                   '--seconds', str(args.warmup + args.duration + 1)],
                                  stdout=subprocess.PIPE, text=True)
        time.sleep(args.warmup)
        t0, c0, b0 = time.monotonic(), cpu_s(node.pid), cpu_s(bridge.pid)
        time.sleep(args.duration)
        wall = time.monotonic() - t0
        node_cpu, bridge_cpu = cpu_s(node.pid) - c0, cpu_s(bridge.pid) - b0
        rtf = factors.mean_since(t0)
        lines = [json.loads(x) for x in client.communicate(timeout=60)[0].splitlines()]
        counts = next(x['counts'] for x in lines if x['event'] == 'counts')
        # the client counted over its whole run: scale its rate to the window
        total = sum(counts.values())
        per_s = total / (args.warmup + args.duration + 1)
        rows.append(('node, bridge, one client (every channel)', rtf, node_cpu / wall,
                     bridge_cpu / wall, 1000.0 * bridge_cpu / (per_s * wall)))
        print(f'client: {total} messages, {per_s:.0f}/s: '
              + ', '.join(f'{t} {n}' for t, n in sorted(counts.items())))
    finally:
        for proc in (client, bridge, node):
            if proc is not None and proc.poll() is None:
                proc.send_signal(signal.SIGINT)
                proc.wait(30)
        factors.close()
    print(f"{'run':<44}{'node RTF':>9}{'node CPU':>10}{'bridge CPU':>12}{'CPU s/1000 msg':>16}")
    for name, rtf, ncpu, bcpu, per in rows:
        print(f'{name:<44}{rtf:>9.3f}{ncpu:>10.2f}'
              + (f'{bcpu:>12.2f}{per:>16.4f}' if bcpu is not None else ''))
    return 0


if __name__ == '__main__':
    sys.exit(main())
