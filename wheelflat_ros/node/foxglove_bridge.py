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

"""The Foxglove bridge: a running node's topics over the Foxglove WebSocket protocol.

:class:`FoxgloveBridge` serves every topic that the node ``track_sim`` of a
namespace publishes as a channel of the Foxglove SDK's WebSocket server
(``foxglove-sdk``), message encoding ``cdr``, schema encoding ``ros2msg``
(the definition with its dependencies, as rosbag2's MCAP writer stores it:
rosbags' typestore writes it).  Nothing is decoded: the subscriptions are
raw (rclpy hands over the CDR bytes) and each message goes to the SDK as
it came.  ``wheelflat-sim view`` (:mod:`wheelflat_ros.commands.view`) runs it.

- Channels are named as in the root namespace: ``/site_a/wheel/contact_force``
  of a node in ``/site_a`` is the channel ``/wheel/contact_force``, so one
  layout serves every namespace and the bags, whose topics have those names.
- The graph is looked at every :data:`DISCOVER_S`: a topic that appears is
  advertised then.  A channel stays advertised when its publisher leaves
  (a node restarting keeps its channels; its subscriptions match again).
- A topic is subscribed in DDS only while a client is subscribed to its
  channel (the SDK's listener tells), so channels nobody watches cost
  nothing.  ``/clock`` is always subscribed: its time is broadcast to the
  clients (the protocol's ``time``), and stamps the messages without a
  stamp of their own.
- A message's log time is its stamp (the node's simulated time) when its
  type starts with one, else the last ``/clock`` time, else the wall time:
  what a bag of ``wheelflat-sim record`` holds, so live and bag look alike.
  When ``/clock`` goes back (the node restarted), the clients are told to
  start a new session.
- Receiving is the live recorder's way (:mod:`wheelflat_ros.bags.live`):
  no executor wake-up per message, but every :data:`BATCH_S` everything
  queued on every subscription taken from its handle.

The SDK's server listens on a loopback port of its own; clients reach it
through :class:`~.ws_front.SubprotocolFront`, which lets the clients that
offer ``foxglove.websocket.v1`` (Lichtblick, ``@foxglove/ws-protocol``) in
as well as those that offer ``foxglove.sdk.v1`` (docs/VIEW.md).
"""

import os
import struct
import sys
import threading
import time
from typing import Dict, List, Optional, Set

from .ws_front import SubprotocolFront
from ..compat import take_raw

#: Wall seconds between two batches of messages taken.
BATCH_S = 0.005
#: Wall seconds between two looks at the graph for new topics.
DISCOVER_S = 0.5
#: Keep-last depth of the bridge's subscriptions: 2 s of samples at 2 kHz.
DEPTH = 4000
#: Most messages taken from one subscription in one go (then the others get a turn).
TAKE_MAX = 5000
#: Messages a client may have waiting in the SDK before its oldest are dropped.
BACKLOG = 1024
#: The node whose topics are served.
NODE_NAME = 'track_sim'
#: A /clock going back by more than this (ns) is a restarted node: a new session.
RESTART_NS = 1_000_000_000
#: The types whose first field is a stamp.
_STAMP_TYPES = ('std_msgs/msg/Header', 'builtin_interfaces/msg/Time')


class BridgeError(Exception):
    """The bridge cannot start (no ROS, the port taken); the message says why."""


def channel_topic(name: str, namespace: str) -> str:
    """Return the channel of graph topic ``name``: ``namespace`` (absolute, '/'-ended) dropped."""
    if namespace != '/' and name.startswith(namespace):
        return '/' + name[len(namespace):]
    return name


def cdr_time_ns(raw) -> int:
    """Return the builtin_interfaces/Time that opens a CDR message (after its 4-byte header)."""
    order = '<' if raw[1] & 1 else '>'
    sec, nanosec = struct.unpack_from(order + 'iI', raw, 4)
    return sec * 1_000_000_000 + nanosec


def ros2msg_schema(store, msgtype: str) -> Optional[bytes]:
    """Return the ros2msg schema of ``msgtype`` (its definition and its dependencies), or None."""
    try:
        text, _ = store.generate_msgdef(msgtype, ros_version=2)
    except Exception:                       # rosbags' TypesysError: a type it does not know
        return None
    return text.encode()


def has_stamp(store, msgtype: str) -> bool:
    """Whether ``msgtype`` starts with a std_msgs/Header or a Time (its stamp)."""
    fields = store.fielddefs.get(msgtype, (None, ()))[1]
    return bool(fields) and fields[0][1][1] in _STAMP_TYPES


class _Forward:
    """One topic: its channel, its raw subscription while a client watches, counts."""

    def __init__(self, name: str, msgtype: str, channel, stamped: bool, publishers):
        self.name = name
        self.msgtype = msgtype
        self.channel = channel
        self.stamped = stamped
        self.publishers = publishers
        self.sub = None
        self.clients: Set[int] = set()
        self.forwarded = 0


class FoxgloveBridge:
    """Serve the topics of ``namespace``'s track_sim at ``host:port`` (Foxglove WebSocket).

    ``namespace`` is absolute and ends in '/'; ``program`` is the name rclpy
    is started with.  :meth:`run` serves until ``stop()`` is true.  ``say``
    prints a line for a person (stderr by default).
    """

    def __init__(self, namespace: str, host: str, port: int, program: str, say=None):
        self.namespace = namespace
        self.host = host
        self.port = port
        self.program = program
        self.say = say or (lambda line: print(line, file=sys.stderr, flush=True))
        self.topics: Dict[str, _Forward] = {}     # by graph name
        self._by_channel: Dict[int, _Forward] = {}
        self._requests: List[tuple] = []          # (subscribe?, channel id, client id)
        self._lock = threading.Lock()
        self._clock_ns: Optional[int] = None
        self._skipped: Set[str] = set()
        self.server = None
        self.front = None
        self.store = None

    # -- the SDK's listener (called from its threads) --------------------------------

    def on_subscribe(self, client, channel) -> None:
        """Note a client's subscription; the main loop subscribes the topic."""
        with self._lock:
            self._requests.append((True, channel.id, client.id))

    def on_unsubscribe(self, client, channel) -> None:
        """Note a client's unsubscription (or its leaving); the main loop acts on it."""
        with self._lock:
            self._requests.append((False, channel.id, client.id))

    # -- running ---------------------------------------------------------------------

    def run(self, stop) -> int:
        """Serve until ``stop()`` returns True; return 0.  Raises :class:`BridgeError`."""
        import rclpy
        from rclpy.signals import SignalHandlerOptions

        from ..topics.cdr import typestore
        self.store = typestore()
        context = rclpy.Context()
        try:
            rclpy.init(args=[self.program], context=context,
                       signal_handler_options=SignalHandlerOptions.NO)
            node = self._make_node(context)
        except Exception as exc:          # rcl's RCLError: a bad ROS_DOMAIN_ID, no middleware
            raise BridgeError(f'cannot start ROS: {exc}') from None
        try:
            self._start_server()
            self._serve(node, stop)
        finally:
            if self.front is not None:
                self.front.stop()
            if self.server is not None:
                self.server.stop()
            node.destroy_node()
            rclpy.try_shutdown(context=context)
        return 0

    def _make_node(self, context):
        from rclpy.node import Node
        from rclpy.parameter import Parameter
        return Node(f'wheelflat_view_{os.getpid()}', context=context,
                    start_parameter_services=False, enable_rosout=False,
                    parameter_overrides=[Parameter('start_type_description_service',
                                                   Parameter.Type.BOOL, False)])

    def _start_server(self) -> None:
        import foxglove
        from foxglove.websocket import Capability
        self.sdk_context = foxglove.Context()
        try:
            self.server = foxglove.start_server(
                name=f'wheelflat_ros {self.namespace}{NODE_NAME}', host='127.0.0.1', port=0,
                capabilities=[Capability.Time], server_listener=self,
                supported_encodings=['cdr'], context=self.sdk_context,
                message_backlog_size=BACKLOG)
        except Exception as exc:
            raise BridgeError(f'cannot start the Foxglove server: {exc}') from None
        try:
            self.front = SubprotocolFront(self.host, self.port, self.server.port)
        except OSError as exc:
            raise BridgeError(f'cannot listen on {self.host}:{self.port}: '
                              f'{exc.strerror or exc}') from None
        self.front.start()

    @property
    def url(self) -> str:
        """Return the address clients connect to."""
        host = f'[{self.host}]' if ':' in self.host else self.host
        return f'ws://{host}:{self.front.port if self.front else self.port}'

    def _serve(self, node, stop) -> None:
        self._discover(node)
        self.say(f'serving {self.namespace}{NODE_NAME} at {self.url} (Foxglove WebSocket, '
                 f'subprotocols foxglove.sdk.v1 and foxglove.websocket.v1); Ctrl-C stops')
        looked = time.monotonic()
        while not stop():
            self._apply_requests(node)
            busy = self._take_all()
            now = time.monotonic()
            if now - looked >= DISCOVER_S:
                self._discover(node)
                looked = now
            time.sleep(BATCH_S if busy else 4 * BATCH_S)

    # -- the graph ---------------------------------------------------------------------

    def _node_publishers(self, node, name: str) -> list:
        ns = self.namespace.rstrip('/') or '/'
        return [p for p in node.get_publishers_info_by_topic(name)
                if p.node_name == NODE_NAME and p.node_namespace == ns]

    def _discover(self, node) -> None:
        """Advertise every topic of the node not yet advertised."""
        from ..topics.catalogue import TOPIC_CLOCK
        for name, types in node.get_topic_names_and_types():
            if name in self.topics or name in self._skipped or len(types) != 1:
                continue
            publishers = self._node_publishers(node, name)
            if not publishers:
                continue
            self._advertise(node, name, types[0], publishers)
        clock = self.topics.get(TOPIC_CLOCK)
        if clock is not None and clock.sub is None:
            self._subscribe(node, clock)

    def _advertise(self, node, name: str, msgtype: str, publishers) -> None:
        import foxglove
        schema = ros2msg_schema(self.store, msgtype)
        if schema is None or _message_class(msgtype) is None:
            self._skipped.add(name)
            self.say(f'warning: {name} ({msgtype}) is not served: no definition of its type')
            return
        channel = foxglove.Channel(
            channel_topic(name, self.namespace), message_encoding='cdr',
            schema=foxglove.Schema(name=msgtype, encoding='ros2msg', data=schema),
            context=self.sdk_context)
        topic = _Forward(name, msgtype, channel, has_stamp(self.store, msgtype), publishers)
        self.topics[name] = topic
        self._by_channel[channel.id()] = topic

    # -- subscriptions -------------------------------------------------------------------

    def _apply_requests(self, node) -> None:
        from ..topics.catalogue import TOPIC_CLOCK
        with self._lock:
            requests, self._requests = self._requests, []
        for subscribe, channel_id, client_id in requests:
            topic = self._by_channel.get(channel_id)
            if topic is None:
                continue
            if subscribe:
                topic.clients.add(client_id)
                if topic.sub is None:
                    self._subscribe(node, topic)
            else:
                topic.clients.discard(client_id)
                if not topic.clients and topic.sub is not None and topic.name != TOPIC_CLOCK:
                    self._take(topic)
                    node.destroy_subscription(topic.sub)
                    topic.sub = None

    def _subscribe(self, node, topic: _Forward) -> None:
        """Subscribe ``topic`` raw, with its publishers' reliability and durability."""
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        pubs = topic.publishers
        best_effort = bool(pubs) and all(
            p.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for p in pubs)
        latched = bool(pubs) and all(
            p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in pubs)
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST,
                         depth=1 if latched else DEPTH,
                         reliability=ReliabilityPolicy.BEST_EFFORT if best_effort
                         else ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                         else DurabilityPolicy.VOLATILE)
        topic.sub = node.create_subscription(_message_class(topic.msgtype), topic.name,
                                             _unused, qos, raw=True)

    # -- forwarding ----------------------------------------------------------------------

    def _take_all(self) -> bool:
        """Forward everything queued; return whether anything was subscribed."""
        from ..topics.catalogue import TOPIC_CLOCK
        clock = self.topics.get(TOPIC_CLOCK)
        if clock is not None and clock.sub is not None:
            self._take(clock)
        busy = False
        for topic in list(self.topics.values()):
            if topic.sub is not None and topic is not clock:
                self._take(topic)
                busy = True
        return busy

    def _take(self, topic: _Forward) -> None:
        from ..topics.catalogue import TOPIC_CLOCK
        is_clock = topic.name == TOPIC_CLOCK
        log = topic.channel.log
        for _ in range(TAKE_MAX):
            taken = take_raw(topic.sub)
            if taken is None:
                break
            raw = taken[0]
            if is_clock:
                ns = cdr_time_ns(raw)
                if self._clock_ns is not None and ns < self._clock_ns - RESTART_NS:
                    self.server.clear_session()
                self._clock_ns = ns
                self.server.broadcast_time(ns)
            elif topic.stamped:
                ns = cdr_time_ns(raw)
            else:
                ns = self._clock_ns if self._clock_ns is not None else time.time_ns()
            log(raw, log_time=ns)
            topic.forwarded += 1


def _message_class(msgtype: str):
    """Return rclpy's message class of ``msgtype`` (``pkg/msg/Name``), or None."""
    import importlib
    try:
        package, kind, name = msgtype.split('/')
        return getattr(importlib.import_module(f'{package}.{kind}'), name)
    except (ValueError, ImportError, AttributeError):
        return None


def _unused(message) -> None:
    """Do nothing: the raw subscriptions' queues are taken directly."""
