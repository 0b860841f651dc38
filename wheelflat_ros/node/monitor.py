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

"""The view of ``wheelflat-sim monitor`` and its ROS side: a live look at a running node.

:class:`Monitor` subscribes, in the node's namespace, to the contact force and the pad
forces (best effort: a slow terminal never holds the node back), to
/diagnostics for the real-time factors, to site/passage_report (transient
local: the last report even if it came before the monitor) and to /rosout
for the node's line per passage, and asks the node's parameter service for its parameters every
few seconds.  The screen (drawn with ``rich``, laid out for a standard
80x24 terminal and wider) shows the contact force and the pad force of the
middle instrumented sleeper as sparklines as wide as the terminal allows,
each column :data:`COLUMN_S` of samples and the largest sample it covers,
so that impacts stay visible.  It runs until its ``stop()`` says so
(:mod:`wheelflat_ros.commands.monitor`: ``q``, Ctrl-C or SIGTERM), or
raises :class:`MonitorError` when ROS does not start or no node appears
within the wait.

What it costs beside the node: the two sample topics come at 2 kHz each,
and an executor wake-up and a message conversion per sample cost some 40 %
of a core.  So they are not in the executor: their raw subscriptions
(on a node of their own that no executor spins) queue the samples, which
are taken every :data:`TAKE_S` (:func:`~wheelflat_ros.compat.take_raw`)
and read straight from their CDR bytes (:func:`wrench_force_z`,
:func:`joint_efforts`); the screen is drawn :data:`REFRESH_HZ` times a
second, and the graph looked at once a second (docs/PERFORMANCE.md).

:class:`MonitorView` holds what has arrived and draws it; it has no ROS in
it, so the drawing is tested on its own.
"""

import collections
import math
import os
import struct
import time
from typing import Dict, List, Sequence, Tuple

from ..compat import take_raw
from ..topics.catalogue import TOPIC_CONTACT, TOPIC_DIAGNOSTICS, TOPIC_REPORT, TOPIC_SLEEPERS

#: Seconds of samples one sparkline column covers (its largest sample is drawn).
COLUMN_S = 0.01
#: Most columns of a sparkline (a wider terminal gets no longer history).
MAX_COLUMNS = 240
#: Screen redraws per second.
REFRESH_HZ = 4.0
#: Seconds between two takes of the queued samples.
TAKE_S = 0.05
#: Keep-last depth of the two sample subscriptions: what may queue between two takes.
SAMPLE_DEPTH = 1000
#: Seconds between two looks at the graph for the node.
GRAPH_EVERY_S = 1.0
#: Seconds between two reads of the node's parameters.
PARAMETERS_EVERY_S = 3.0
#: Columns of a sparkline's label and of its value.
LABEL_WIDTH, VALUE_WIDTH = 16, 24
#: Sparkline levels, lowest first.
BLOCKS = '▁▂▃▄▅▆▇█'
#: The parameters the view shows, in this order (the rest is one `ros2 param dump` away).
SHOWN_PARAMETERS = ('vehicle_model', 'speed_kmh', 'flat_shape', 'flat_length_mm',
                    'axle_flat_lengths_mm', 'contact_model', 'sensor_model', 'time_step_s',
                    'sample_rate_hz', 'real_time_factor', 'n_sleepers', 'instrumented_sleepers')


#: A train's report shows its own status and at most this many of its wheels'.
TRAIN_WHEELS_SHOWN = 4


def report_lines(statuses) -> list:
    """Return the lines of the site's report: a passage's every wheel, or a train's worst.

    A passage's statuses carry its number (key ``passage``); a train's
    first status is the train's own (key ``train``), shown with its
    :data:`TRAIN_WHEELS_SHOWN` wheels of the highest level and peak.
    """
    keys = {kv.key: kv.value for status in statuses[:1] for kv in status.values}
    if 'train' not in keys:
        return [f"passage {keys.get('passage', '?')}, {status.message}" for status in statuses]

    def rank(status):
        level = int.from_bytes(status.level, 'little') if isinstance(status.level, bytes) \
            else int(status.level)
        peak = next((kv.value for kv in status.values if kv.key == 'peak_load_kN'), 'nan')
        try:
            return level, float(peak)
        except ValueError:
            return level, float('-inf')
    worst = sorted(statuses[1:], key=rank, reverse=True)[:TRAIN_WHEELS_SHOWN]
    hidden = len(statuses) - 1 - len(worst)
    return ([statuses[0].message] + [status.message for status in worst]
            + ([f'(and {hidden} more wheels)'] if hidden > 0 else []))


class MonitorError(Exception):
    """The monitor cannot go on: ROS does not start, or no node appears within the wait."""


def sparkline(values: Sequence[float], width: int, low: float, high: float) -> str:
    """Return ``values`` as ``width`` block characters, each the largest value it covers."""
    if width <= 0 or not values:
        return ''
    n = len(values)
    width = min(width, n)
    columns = [max(values[c * n // width:(c + 1) * n // width]) for c in range(width)]
    span = high - low
    out = []
    for value in columns:
        level = 0 if span <= 0.0 else int((value - low) / span * (len(BLOCKS) - 1) + 0.5)
        out.append(BLOCKS[min(max(level, 0), len(BLOCKS) - 1)])
    return ''.join(out)


def parameter_values(names: Sequence[str], values) -> Dict[str, object]:
    """Return a GetParameters answer as ``{name: plain value}`` (lists as lists).

    A name the node does not have (NOT_SET) is left out.
    """
    from rclpy.parameter import parameter_value_to_python
    out: Dict[str, object] = {}
    for name, message in zip(names, values):
        value = parameter_value_to_python(message)
        if value is None:
            continue
        out[name] = value if isinstance(value, (str, bool, int, float)) else list(value)
    return out


def ask_parameters(node, executor, fqn: str, names: Sequence[str],
                   timeout_s: float) -> Dict[str, object]:
    """Ask the node ``fqn`` for the values of ``names`` through its get_parameters service.

    Spins ``executor`` (which holds ``node``) until the answer comes;
    raises :class:`MonitorError` (one line) if the service does not appear
    or answer within ``timeout_s``.  ``wheelflat-sim record-live`` stores
    the answer as the bag's params.yaml; the monitor asks the same service
    without waiting (:meth:`Monitor._look_for_node`).
    """
    from rcl_interfaces.srv import GetParameters
    client = node.create_client(GetParameters, fqn + '/get_parameters')
    try:
        if not client.wait_for_service(timeout_sec=timeout_s):
            raise MonitorError(f'{fqn} offers no get_parameters service within {timeout_s:g} s')
        future = client.call_async(GetParameters.Request(names=list(names)))
        deadline = time.monotonic() + timeout_s
        while not future.done():
            if time.monotonic() > deadline:
                raise MonitorError(f'{fqn} did not answer get_parameters within '
                                   f'{timeout_s:g} s')
            executor.spin_once(timeout_sec=0.05)
        result = future.result()
        if result is None:
            raise MonitorError(f'{fqn} gave no answer to get_parameters')
        return parameter_values(names, result.values)
    finally:
        node.destroy_client(client)


class MonitorView:
    """What the monitor has received, and the screen it makes of it."""

    def __init__(self, namespace: str, sample_rate_hz: float = 2000.0):
        self.namespace = namespace
        self.found = False
        self.sample_rate_hz = float(sample_rate_hz)
        size = self._history_size()
        self.contact_kn: collections.deque = collections.deque(maxlen=size)
        self.pad_kn: collections.deque = collections.deque(maxlen=size)
        self.pad_name = ''
        self.diagnostics: Dict[str, str] = {}
        self.level = ''
        self.message = ''
        self.passage_line = ''
        self.report_lines: List[str] = []   # the site's last report, one line per wheel
        self.parameters: Dict[str, object] = {}

    def _history_size(self) -> int:
        return MAX_COLUMNS * self.per_column()

    def per_column(self) -> int:
        """Return the samples one sparkline column covers (COLUMN_S of them)."""
        return max(1, int(round(COLUMN_S * self.sample_rate_hz)))

    def set_sample_rate(self, hz: float) -> None:
        """Take the node's sample rate (the columns keep COLUMN_S each)."""
        if hz > 0.0 and hz != self.sample_rate_hz:
            self.sample_rate_hz = float(hz)
            size = self._history_size()
            self.contact_kn = collections.deque(self.contact_kn, maxlen=size)
            self.pad_kn = collections.deque(self.pad_kn, maxlen=size)

    @property
    def shown_namespace(self) -> str:
        """Return the namespace as ROS writes it ('/' or '/site_a')."""
        return self.namespace.rstrip('/') or '/'

    def add_contact(self, force_n: float) -> None:
        """Take one contact force sample [N]."""
        self.contact_kn.append(force_n / 1e3)

    def add_contacts(self, forces_n: Sequence[float]) -> None:
        """Take contact force samples [N], oldest first."""
        self.contact_kn.extend(f / 1e3 for f in forces_n)

    def add_sleepers(self, names: Sequence[str], efforts: Sequence[float]) -> None:
        """Take one sample of the pad forces; the middle instrumented sleeper is shown."""
        if names:
            middle = len(names) // 2
            self.add_pads(names[middle], [efforts[middle]])

    def add_pads(self, name: str, forces_n: Sequence[float]) -> None:
        """Take pad force samples [N] of sleeper ``name``, oldest first."""
        self.pad_name = name
        self.pad_kn.extend(f / 1e3 for f in forces_n)

    def render(self, width: int = 80):
        """Return the screen as a rich renderable, ``width`` columns wide (80 and up)."""
        from rich.console import Group
        from rich.rule import Rule
        from rich.text import Text

        title = Rule(f'wheelflat_ros monitor: {self.namespace.rstrip("/")}/track_sim (q quits)')
        if not self.found:
            return Group(title, Text(f'no track_sim node found in namespace '
                                     f'{self.shown_namespace!r} yet: waiting (start one with '
                                     '`make run`; q quits)'))
        d = {key: _number(value) for key, value in self.diagnostics.items()}
        status = Text(
            f"real-time factor {d.get('real_time_factor_achieved', '?')} "
            f"(target {d.get('real_time_factor_target', '?')}, solver alone "
            f"{d.get('solver_real_time_factor', '?')})  passage {d.get('passage_index', '?')} "
            f" {d.get('sample_rate_hz', '?')} Hz samples  {self.level} {self.message}")
        spark_width = max(10, min(MAX_COLUMNS, width - LABEL_WIDTH - VALUE_WIDTH - 2))
        lines, shown_s = self._sparklines(spark_width)
        caption = Text(f'{" " * (LABEL_WIDTH + 1)}each column {COLUMN_S * 1e3:g} ms, its '
                       f'largest sample: the last {shown_s:.2g} s', style='dim')
        report = Text.assemble(('site report ', 'bold'), '\n'.join(self.report_lines) or
                               'no site report yet (a passage over the shear bridges gives '
                               'one)')
        shown = '  '.join(f'{name}={_compact(self.parameters[name])}'
                          for name in SHOWN_PARAMETERS if name in self.parameters)
        params = Text.assemble(('parameters ', 'bold'), shown or 'not read yet')
        return Group(title, status, lines, caption,
                     Text(self.passage_line or 'no passage finished yet'), report, params)

    def _sparklines(self, spark_width: int) -> Tuple[object, float]:
        """Return the two sparkline rows (a rich grid) and the seconds they show."""
        from rich.table import Table
        per_column = self.per_column()
        lines = Table.grid(padding=(0, 1))
        lines.add_column(width=LABEL_WIDTH, no_wrap=True)
        lines.add_column(no_wrap=True)
        lines.add_column(no_wrap=True)
        shown_s = 0.0
        for label, values in (('contact force', self.contact_kn),
                              (f'pad {self.pad_name}', self.pad_kn)):
            recent = list(values)[-spark_width * per_column:]
            if recent:
                low, high = min(0.0, min(recent)), max(recent)
                columns = -(-len(recent) // per_column)
                shown_s = max(shown_s, columns * COLUMN_S)
                lines.add_row(label, sparkline(recent, columns, low, high),
                              f'{recent[-1]:8.1f} kN (max {high:.1f})')
            else:
                lines.add_row(label, 'no samples yet', '')
        return lines, shown_s


def _compact(value) -> str:
    """Return a parameter value short: a run of whole numbers as 'first..last'."""
    if isinstance(value, list):
        if len(value) > 2 and all(isinstance(v, int) for v in value) and \
                value == list(range(value[0], value[0] + len(value))):
            return f'{value[0]}..{value[-1]}'
        return '[' + ','.join(f'{v:g}' if isinstance(v, float) else str(v) for v in value) + ']'
    return f'{value:g}' if isinstance(value, float) else str(value)


# -- the samples' CDR -----------------------------------------------------------------

def _align(offset: int, size: int) -> int:
    return (offset + size - 1) // size * size


def _after_string(raw, offset: int, order: str) -> int:
    """Return the body offset (after the 4-byte CDR header) past the string at ``offset``."""
    offset = _align(offset, 4)
    (length,) = struct.unpack_from(order + 'I', raw, 4 + offset)
    return offset + 4 + length


def _order(raw) -> str:
    return '<' if raw[1] & 1 else '>'


def _after_header(raw, order: str) -> int:
    """Return the offset after a std_msgs/Header (stamp, frame_id) at the body's start."""
    return _after_string(raw, 8, order)


def wrench_force_z(raw) -> float:
    """Return force.z of a serialised geometry_msgs/WrenchStamped (CDR bytes)."""
    order = _order(raw)
    offset = _align(_after_header(raw, order), 8) + 16
    return struct.unpack_from(order + 'd', raw, 4 + offset)[0]


def joint_efforts(raw, index: int) -> Tuple[str, float]:
    """Return (name, effort) of joint ``index`` of a serialised sensor_msgs/JointState."""
    order = _order(raw)
    offset = _align(_after_header(raw, order), 4)
    (count,) = struct.unpack_from(order + 'I', raw, 4 + offset)
    offset += 4
    name = ''
    for i in range(count):
        end = _after_string(raw, offset, order)
        if i == index:
            start = _align(offset, 4) + 4
            name = bytes(raw[4 + start:4 + end - 1]).decode('utf-8', 'replace')
        offset = end
    for array in ('position', 'velocity', 'effort'):
        offset = _align(offset, 4)
        (n,) = struct.unpack_from(order + 'I', raw, 4 + offset)
        offset += 4
        if n:                                # an empty sequence has no element to align
            offset = _align(offset, 8)
        if array == 'effort':
            if index >= n:
                raise ValueError(f'no effort {index} in a JointState of {n}')
            return name, struct.unpack_from(order + 'd', raw, 4 + offset + 8 * index)[0]
        offset += 8 * n
    raise AssertionError('unreachable')


def joint_count(raw) -> int:
    """Return how many joints (names) a serialised sensor_msgs/JointState has."""
    order = _order(raw)
    offset = _align(_after_header(raw, order), 4)
    return struct.unpack_from(order + 'I', raw, 4 + offset)[0]


def _number(text: str) -> str:
    """Return a diagnostics value with at most three decimals (text as it is if no number)."""
    try:
        value = float(text)
    except ValueError:
        return text
    return f'{value:.3g}' if abs(value) < 1e4 and value != int(value) else text


def _unused(message) -> None:
    """Do nothing: the callback of the sample subscriptions, which no executor runs."""


def _take_all(subscription) -> List[bytes]:
    """Return the raw messages queued on ``subscription`` (at most 2 SAMPLE_DEPTH)."""
    out = []
    for _ in range(2 * SAMPLE_DEPTH):
        taken = take_raw(subscription)
        if taken is None:
            break
        out.append(taken[0])
    return out


class Monitor:
    """The ROS side: subscriptions, the parameter client, the refresh loop.

    ``namespace`` is the node's (absolute, ending in '/'); ``program`` is
    the name rclpy is started with (its ``argv[0]``).
    """

    def __init__(self, namespace: str, program: str):
        self.namespace = namespace
        self.program = program
        self.view = MonitorView(namespace)
        self.fqn = namespace + 'track_sim'
        self._asked = -math.inf

    def run(self, wait_s: float, stop) -> int:
        """Show the node until ``stop()`` returns True; 0 waits for the node for ever.

        Returns 0; raises :class:`MonitorError` if ROS does not start or if
        no node is found within ``wait_s`` seconds.
        """
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rich.live import Live
        from rclpy.signals import SignalHandlerOptions

        context = rclpy.Context()
        try:
            rclpy.init(args=[self.program], context=context,
                       signal_handler_options=SignalHandlerOptions.NO)
            node, samples = self._make_nodes(context)
        except Exception as exc:          # rcl's RCLError: a bad ROS_DOMAIN_ID, no middleware
            raise MonitorError(f'cannot start ROS: {exc}') from None
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)           # not ``samples``: its queues are taken as they fill
        began = time.monotonic()
        try:
            with Live(self.view.render(), auto_refresh=False, screen=False,
                      transient=True) as live:
                drawn = looked = -math.inf
                while not stop():
                    executor.spin_once(timeout_sec=TAKE_S)
                    now = time.monotonic()
                    if now - looked >= GRAPH_EVERY_S:
                        self._look_for_node(node, now)
                        looked = now
                    if not self.view.found and wait_s and now - began > wait_s:
                        live.stop()
                        raise MonitorError(
                            f'no track_sim node in namespace {self.view.shown_namespace!r} after '
                            f'{wait_s:g} s: start one (`make run`) or give its namespace '
                            'with --namespace')
                    self._take_samples()
                    if now - drawn >= 1.0 / REFRESH_HZ:
                        live.update(self.view.render(live.console.width), refresh=True)
                        drawn = now
        finally:
            executor.shutdown(timeout_sec=0.5)
            samples.destroy_node()
            node.destroy_node()
            rclpy.try_shutdown(context=context)
        return 0

    def _make_nodes(self, context):
        """Return the node in the executor and the node of the two sample subscriptions."""
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import WrenchStamped
        from rcl_interfaces.msg import Log
        from rcl_interfaces.srv import GetParameters
        from rclpy.node import Node
        from rclpy.parameter import Parameter
        from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy)
        from sensor_msgs.msg import JointState

        def make(name):
            return Node(name, context=context, start_parameter_services=False,
                        enable_rosout=False,
                        parameter_overrides=[Parameter('start_type_description_service',
                                                       Parameter.Type.BOOL, False)])
        node = make(f'wheelflat_monitor_{os.getpid()}')
        samples = make(f'wheelflat_monitor_samples_{os.getpid()}')
        best_effort = QoSProfile(depth=SAMPLE_DEPTH, history=HistoryPolicy.KEEP_LAST,
                                 reliability=ReliabilityPolicy.BEST_EFFORT,
                                 durability=DurabilityPolicy.VOLATILE)
        self._contact = samples.create_subscription(
            WrenchStamped, self.namespace + TOPIC_CONTACT, _unused, best_effort, raw=True)
        self._pads = samples.create_subscription(
            JointState, self.namespace + TOPIC_SLEEPERS, _unused, best_effort, raw=True)
        node.create_subscription(DiagnosticArray, TOPIC_DIAGNOSTICS, self._diagnostics, 10)
        report = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL)
        node.create_subscription(DiagnosticArray, self.namespace + TOPIC_REPORT, self._report,
                                 report)
        rosout = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL)
        node.create_subscription(Log, '/rosout', self._log, rosout)
        self._client = node.create_client(GetParameters, self.fqn + '/get_parameters')
        return node, samples

    def _take_samples(self) -> None:
        """Take the samples queued on the two sample subscriptions into the view."""
        forces = [wrench_force_z(raw) for raw in _take_all(self._contact)]
        if forces:
            self.view.add_contacts(forces)
        pads = _take_all(self._pads)
        if pads:
            middle = joint_count(pads[-1]) // 2
            efforts = [joint_efforts(raw, middle) for raw in pads]
            self.view.add_pads(efforts[-1][0], [effort for _, effort in efforts])

    def _look_for_node(self, node, now: float) -> None:
        names = node.get_node_names_and_namespaces()
        self.view.found = ('track_sim', self.view.shown_namespace) in names
        if self.view.found and now - self._asked >= PARAMETERS_EVERY_S \
                and self._client.service_is_ready():
            from rcl_interfaces.srv import GetParameters
            self._asked = now
            future = self._client.call_async(GetParameters.Request(names=list(SHOWN_PARAMETERS)))
            future.add_done_callback(self._parameters)

    def _parameters(self, future) -> None:
        result = future.result()
        if result is not None:
            self.view.parameters.update(parameter_values(SHOWN_PARAMETERS, result.values))

    def _diagnostics(self, msg) -> None:
        for status in msg.status:
            if status.name == f'{self.fqn.lstrip("/")}: simulation':
                self.view.diagnostics = {kv.key: kv.value for kv in status.values}
                try:
                    self.view.set_sample_rate(float(self.view.diagnostics['sample_rate_hz']))
                except (KeyError, ValueError):
                    pass
                self.view.level = {0: 'OK', 1: 'WARN', 2: 'ERROR'}.get(
                    int.from_bytes(status.level, 'little') if isinstance(status.level, bytes)
                    else int(status.level), '')
                self.view.message = status.message

    def _report(self, msg) -> None:
        self.view.report_lines = report_lines(msg.status)

    def _log(self, msg) -> None:
        logger = self.fqn.strip('/').replace('/', '.')
        if msg.name == logger and msg.msg.startswith(('passage ', 'train ')):
            self.view.passage_line = msg.msg
