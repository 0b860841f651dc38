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


"""``wheelflat-sim record-live``: record a running ROS graph into a rosbag2 bag.

The command subscribes, in a process of its own, to the node's topics
(``/clock``, the sample topics and the site's report ``site/passage_report``,
in the root namespace; for a wagon node,
whose ``axle_k/...`` topics appear in the graph, those of every axle:
:func:`wheelflat_ros.bags.live.default_topics`), to the topics named, or to
every topic of the graph (``--all``), with the raw subscriptions of
:class:`wheelflat_ros.bags.live.LiveRecorder`, and writes the messages into
DIR with :class:`wheelflat_ros.bags.writer.RawBagWriter` as they come, as
``ros2 bag record`` does: DIR holds no metadata.yaml until the bag is closed
cleanly, on SIGINT or SIGTERM or after ``--duration``.  The bag is flushed
every :data:`FLUSH_S` s of wall time, so a SIGKILL loses at most the
messages taken since the last flush (about FLUSH_S + BATCH_S s of them).

Before recording it waits (up to ``--wait``) for the topics to have
publishers, for the subscriptions to match them and, with
``--use-sim-time``, for the first /clock tick; ``--duration`` counts from
then.

At the end the command prints, per topic, the messages received and, for
messages with a stamp (a std_msgs/Header first, or /clock's time), the
stamp grid: :func:`wheelflat_ros.bags.stamps.stamp_gaps`.  The node's
stamps are on a fixed grid (2 kHz by default, /clock 200 Hz), so a missing
stamp is a dropped message.
"""

import os
import sys
import time
from typing import Dict, List, Optional, Tuple

from ..bags.live import (BATCH_S, default_plan, default_topics, is_hidden, LiveRecorder,
                         message_class, node_wheels, site_topics, subscription_depth)
from ..bags.stamps import ON_GRID, stamp_gaps
from ..bags.writer import STORAGES
from .common import (check_out_dir, CommandError, params_yaml, parse_count, parse_seconds, PROG,
                     UsageError)
from .place import BagPlace, StopSignals

#: Wall seconds between two flushes of the bag (what a SIGKILL loses at most).
FLUSH_S = 0.5
#: Default of ``--wait`` [s]: how long to wait for the topics to appear.
DEFAULT_WAIT_S = 5.0
#: With ``--all``: how often to look for topics that appeared since [s].
DISCOVERY_S = 1.0
#: How often the progress line is updated (on a terminal only) [s].
PROGRESS_S = 1.0
#: Largest ROS_DOMAIN_ID whose DDS ports fit (Fast DDS: 7400 + 250 * id + offsets).
MAX_DOMAIN_ID = 232
#: Name of the recorder's node.
NODE_NAME = 'wheelflat_record_live'
#: The node whose parameters the bag's params.yaml holds (root namespace, as the topics).
NODE_FQN = '/track_sim'
#: The file beside the bag with them.
PARAMS_FILE = 'params.yaml'
#: Longest wait for the node's get_parameters service [s] (at most --wait).
PARAMS_WAIT_S = 10.0
#: Longest wait for the publishers' node names, to tell whether the node is there [s].
PARAMS_SETTLE_S = 2.0
#: The node name rmw gives a publisher before discovery has told it.
UNKNOWN_NODE = '_NODE_NAME_UNKNOWN_'


# -- input ------------------------------------------------------------------------


def check_topic(name: str) -> str:
    """Return the topic ``name`` fully qualified (root namespace), or raise UsageError."""
    from rclpy.exceptions import InvalidTopicNameException
    from rclpy.validate_full_topic_name import validate_full_topic_name
    full = name if name.startswith('/') else '/' + name
    try:
        validate_full_topic_name(full)
    except InvalidTopicNameException as exc:
        reason = str(exc).strip().splitlines()[0].rstrip(':')   # rcl adds the name, a caret
        reason = reason.replace('Invalid topic name: ', '')
        raise UsageError(f'topic {name!r} is not a valid topic name: {reason}') from None
    return full


# -- the graph -----------------------------------------------------------------------

def _wait_for_topics(node, wanted, wait_s, stop, own) -> Dict[str, tuple]:
    """Wait until every topic of ``wanted`` has a publisher; {topic: (type, publishers)}."""
    deadline = time.monotonic() + wait_s
    while True:
        graph = dict(node.get_topic_names_and_types())
        found = {}
        for topic in wanted:
            publishers = _publishers(node, topic, own) if topic in graph else []
            if publishers:
                found[topic] = (graph[topic][0], publishers)
        if len(found) == len(wanted):
            return found
        if stop():
            raise KeyboardInterrupt
        if time.monotonic() >= deadline:
            missing = [t for t in wanted if t not in found]
            seen = ', '.join(t for t in sorted(graph) if _publishers(node, t, own))
            raise UsageError(f'topic {missing[0]!r} has no publisher after {wait_s:g} s '
                             f'(--wait); the graph has publishers on: {seen or "no topic"}')
        time.sleep(0.05)


def _own(node) -> tuple:
    """Return the (name, namespace) of ``node``: the recorder's own endpoints to leave out."""
    return node.get_name(), node.get_namespace()


def _publishers(node, topic: str, own) -> list:
    """Return the publishers of ``topic`` (rclpy TopicEndpointInfo), not the recorder's."""
    return [p for p in node.get_publishers_info_by_topic(topic)
            if (p.node_name, p.node_namespace) != own]


def _graph_topics(node, own, skip) -> Dict[str, tuple]:
    """Return every non-hidden topic with a publisher: {topic: (type, publishers)}."""
    found = {}
    for topic, types in node.get_topic_names_and_types():
        if topic in skip or is_hidden(topic):
            continue
        publishers = _publishers(node, topic, own)
        if publishers:
            found[topic] = (types[0], publishers)
    return found


def _recordable(store, topic: str, msgtype: str):
    """Return (rclpy class, None) or (None, the reason ``topic`` cannot be recorded)."""
    if msgtype not in store.fielddefs:
        return None, (f"topic {topic!r} has type {msgtype!r}, which is not in ROS 2 Jazzy's "
                      'typestore (rosbags)')
    cls = message_class(msgtype)
    if cls is None:
        return None, (f'topic {topic!r} has type {msgtype!r}, whose Python message package '
                      'is not installed')
    return cls, None


# -- the report ---------------------------------------------------------------------

def _warn(message: str) -> None:
    print(f'{PROG}: warning: {message}', file=sys.stderr, flush=True)


def _ns_text(ns: Optional[int]) -> str:
    return 'n/a' if ns is None else f'{ns * 1e-9:.9g} s'


def format_report(recorder: LiveRecorder, counts: Dict[str, int], wall_s: float,
                  out_text: str, storage: str) -> str:
    """Return the end-of-recording report (one line per topic)."""
    total = sum(counts.values())
    rate = total / wall_s if wall_s > 0 else 0.0
    lines = [f"{'recorded':<24}{total} messages in {wall_s:.2f} s ({rate:.0f} messages/s)"]
    for name, topic in recorder.topics.items():
        if not topic.record:
            continue
        line = f'{name:<24}{counts.get(name, 0)} messages'
        g = stamp_gaps(topic.stamps) if topic.stamped else None
        if not counts.get(name):
            pass
        elif g is None:
            line += '; no stamps'
        elif g['period_ns'] is None:
            line += '; too few stamps for a grid'
        elif g['on_grid'] < ON_GRID:
            line += (f"; stamps {_ns_text(g['first_ns'])} to {_ns_text(g['last_ns'])}, not "
                     f"on a grid (median step {_ns_text(g['period_ns'])})")
        else:
            line += (f"; stamps {_ns_text(g['first_ns'])} to {_ns_text(g['last_ns'])} every "
                     f"{_ns_text(g['period_ns'])}: {g['missing']} missing in {g['gaps']} gaps"
                     + (f" (longest step {_ns_text(g['largest_gap_ns'])})" if g['gaps'] else '')
                     + f", {g['repeated']} repeated, {g['backwards']} backwards")
        lines.append(line)
    lines.append(f"{'written':<24}{out_text} ({storage})")
    return '\n'.join(lines)


# -- the command --------------------------------------------------------------------

def check_domain_id() -> None:
    """Raise UsageError for a ROS_DOMAIN_ID that DDS cannot use (Fast DDS exits on it)."""
    text = os.environ.get('ROS_DOMAIN_ID', '').strip()
    if not text:
        return
    try:
        value = int(text)
    except ValueError:
        value = -1
    if not 0 <= value <= MAX_DOMAIN_ID:
        raise UsageError(f'ROS_DOMAIN_ID: got {text!r}, allowed a whole number in '
                         f'[0, {MAX_DOMAIN_ID}] (the DDS port range)')


def record_live_command(args) -> int:
    """``wheelflat-sim record-live``: subscribe, record into DIR until a signal or --duration."""
    duration = parse_seconds('--duration', args.duration)
    wait_s = parse_seconds('--wait', args.wait, DEFAULT_WAIT_S)
    if args.all and args.topics:
        raise UsageError('give TOPICs or --all, not both')
    named = [check_topic(t) for t in (args.topics or default_topics())]
    named = list(dict.fromkeys(named))
    depth = parse_count('--depth', args.depth, 1)
    check_domain_id()
    place = BagPlace(check_out_dir(args.out), args.out, args.force)
    with StopSignals() as signals:
        return _record(args, place, named, duration, wait_s, depth,
                       lambda: signals.received is not None)


def _record(args, place, named, duration, wait_s, depth, stop) -> int:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions

    from ..bags.writer import RawBagWriter, typestore

    store = typestore()
    plan = default_plan()
    depth = depth or subscription_depth(plan)
    context = rclpy.Context()
    node = None
    executor = None
    try:
        try:
            rclpy.init(args=[PROG], context=context,
                       signal_handler_options=SignalHandlerOptions.NO)
            node = Node(NODE_NAME, context=context, start_parameter_services=False,
                        enable_rosout=False, parameter_overrides=[
                            Parameter('start_type_description_service', Parameter.Type.BOOL,
                                      False)])
        except Exception as exc:       # rcl's RCLError: a bad ROS_DOMAIN_ID, no middleware
            raise CommandError(f'cannot start ROS: {exc}') from None
        own = _own(node)
        if args.all:
            found = _wait_for_all(node, wait_s, stop, own)
        else:
            found = _wait_for_topics(node, named, wait_s, stop, own)
            if not args.topics:          # the node's topics: its axles' and site's too
                wheels, site = _wait_for_node_topics(node, stop, own)
                if wheels > 1 or site:
                    found = _wait_for_topics(node, default_topics(wheels) + site, wait_s,
                                             stop, own)
        classes = {}
        for topic, (msgtype, _) in sorted(found.items()):
            cls, reason = _recordable(store, topic, msgtype)
            if cls is None and not args.all:
                raise UsageError(reason)
            if cls is None:
                _warn(reason + '; not recorded')
            else:
                classes[topic] = cls
        if args.use_sim_time and '/clock' not in classes:
            clock = _wait_for_topics(node, ['/clock'], wait_s, stop, own)
            cls, reason = _recordable(store, '/clock', clock['/clock'][0])
            if cls is None:
                raise UsageError(reason)
        if stop():
            raise KeyboardInterrupt
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        params = _node_params(node, executor, found, bool(args.topics or args.all), wait_s)
        try:
            place.prepare()
            writer = RawBagWriter(place.out, args.storage)
            place.keep()                   # a live recording is kept, even if cut short
            if params is not None:
                with open(os.path.join(place.out, PARAMS_FILE), 'w', encoding='utf-8') as f:
                    f.write(params_yaml(params, f'the node {NODE_FQN} as recorded'))
        except OSError as exc:
            raise CommandError(f'--out {args.out!r}: cannot write the bag: '
                               f'{exc.strerror or exc}') from None
        writer.set_custom_data('wheelflat_ros.receive_time',
                               '/clock' if args.use_sim_time else 'system clock')
        recorder = LiveRecorder(node, writer, depth, args.use_sim_time, store)
        return _run(args, node, executor, writer, recorder, found, classes, duration, stop,
                    wait_s)
    finally:
        if executor is not None:
            executor.shutdown(timeout_sec=0.5)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=context)


# -- the node's parameters -------------------------------------------------------------

def _node_params(node, executor, found, optional: bool, wait_s: float) -> Optional[Dict]:
    """Return the resolved parameters of the node (its parameter services), or None.

    They go into the bag as params.yaml (``plot`` takes g and the time step
    from it).  A node that cannot be asked gets one warning line and the
    recording goes on without them; with TOPICs or ``--all`` and no
    track_sim node in the graph (nor publishing one of ``found``'s
    topics), nothing is said.
    """
    from .. import schema
    from ..node.monitor import ask_parameters, MonitorError
    if optional and not _node_present(node, list(found), min(wait_s, PARAMS_SETTLE_S)):
        return None
    names = [p.name for p in schema.PARAMETERS]
    try:
        return schema.resolve(ask_parameters(node, executor, NODE_FQN, names,
                                             min(wait_s, PARAMS_WAIT_S)))
    except (MonitorError, schema.ParameterError) as exc:
        _warn(f'cannot ask {NODE_FQN} for its parameters ({exc}): no {PARAMS_FILE} beside '
              f'the bag (plot then assumes g = {schema.lookup("gravity_mps2").default:g} '
              'm/s^2); recording anyway')
        return None


def _node_present(node, topics, settle_s: float) -> bool:
    """Whether the node NODE_FQN is in the graph or publishes one of ``topics``.

    DDS tells the node names of the publishers (and the graph's nodes) a
    little after the publishers themselves: up to ``settle_s`` is given for
    the publishers' names to be known.
    """
    key = (NODE_FQN.rsplit('/', 1)[1], '/')
    deadline = time.monotonic() + settle_s
    while True:
        if key in node.get_node_names_and_namespaces():
            return True
        owners = [(p.node_name, p.node_namespace) for topic in topics
                  for p in node.get_publishers_info_by_topic(topic)]
        if key in owners:
            return True
        if all(name != UNKNOWN_NODE for name, _ in owners) or time.monotonic() >= deadline:
            return False
        time.sleep(0.05)


# -- the waits ----------------------------------------------------------------------

def _wait_for_node_topics(node, stop, own, settle_s: float = 0.5) -> Tuple[int, List[str]]:
    """Return :func:`node_wheels` and :func:`site_topics` of what the graph shows in ``settle_s``.

    Called once the node's axle-1 topics have publishers: DDS announces the
    node's other publishers (the axle_k/ and the site's topics) a little
    later and in no fixed order, so every topic with a publisher seen
    within ``settle_s`` counts.
    """
    deadline = time.monotonic() + settle_s
    seen = set()
    while True:
        seen.update(t for t, _ in node.get_topic_names_and_types() if _publishers(node, t, own))
        if stop() or time.monotonic() >= deadline:
            return node_wheels(seen), site_topics(seen)
        time.sleep(0.05)


def _wait_for_all(node, wait_s, stop, own) -> Dict[str, tuple]:
    """``--all``: wait for the first topic, then 0.5 s more for the rest of the graph."""
    deadline = time.monotonic() + wait_s
    while True:
        found = _graph_topics(node, own, ())
        if found:
            break
        if stop():
            raise KeyboardInterrupt
        if time.monotonic() >= deadline:
            raise UsageError(f'no topic has a publisher after {wait_s:g} s (--wait)')
        time.sleep(0.05)
    settle = time.monotonic() + 0.5
    while time.monotonic() < settle and not stop():
        time.sleep(0.05)
    return _graph_topics(node, own, ())


def _wait_for_matches(recorder, wait_s: float, stop) -> None:
    """Wait up to ``wait_s`` until every subscription has matched a publisher.

    DDS matches a new subscription with the publishers one by one, which
    takes a while on a busy machine; ``--duration`` (and, with
    ``--use-sim-time``, the first /clock tick) counts from then.  A topic
    whose publishers have left the graph meanwhile is not waited for (it
    stays subscribed, for a publisher that comes back).  A subscription
    still unmatched (an incompatible QoS) gets a warning.
    """
    node = recorder.node
    own = _own(node)
    deadline = time.monotonic() + wait_s
    while not stop():
        unmatched = [t.name for t in recorder.topics.values()
                     if t.sub.get_publisher_count() == 0 and _publishers(node, t.name, own)]
        if not unmatched:
            return
        if time.monotonic() >= deadline:
            _warn(f"no publisher matched the subscription of {', '.join(unmatched)} within "
                  f'{wait_s:g} s (--wait): an incompatible QoS?')
            return
        time.sleep(0.02)


def _wait_for_first_tick(executor, recorder, wait_s: float, stop) -> None:
    """``--use-sim-time``: record until the first /clock tick, up to ``wait_s``.

    A matched /clock subscription can still get its first tick after the
    samples' (the middleware delivers each reader on its own; on a loaded
    machine more than 2 s later was seen), so ``--duration`` counts from
    that tick; the messages received meanwhile are kept and get its time.
    """
    deadline = time.monotonic() + wait_s
    while not stop() and not recorder.has_tick():
        if time.monotonic() >= deadline:
            _warn(f'no /clock tick arrived within {wait_s:g} s (--wait): the receive times '
                  'are 0 until one does')
            return
        executor.spin_once(timeout_sec=0.05)
        recorder.collect()
        time.sleep(BATCH_S)


def _run(args, node, executor, writer, recorder, found, classes, duration, stop,
         wait_s) -> int:
    """Subscribe, record until ``stop()`` or ``duration``, close the bag, report."""
    recorder.skipped.update(t for t in found if t not in classes)
    for topic, cls in classes.items():
        recorder.add(topic, found[topic][0], cls, found[topic][1])
    if args.use_sim_time and recorder.clock is None:
        cls = message_class('rosgraph_msgs/msg/Clock')
        recorder.add('/clock', 'rosgraph_msgs/msg/Clock', cls, record=False)
    _wait_for_matches(recorder, wait_s, stop)
    if args.use_sim_time:
        _wait_for_first_tick(executor, recorder, wait_s, stop)
    quiet = args.quiet or not getattr(sys.stderr, 'isatty', lambda: False)()
    began = time.monotonic()
    flushed = progressed = discovered = began
    silence_checked = False              # has the first --wait of recording brought anything?
    try:
        try:
            while not stop():
                now = time.monotonic()
                if duration is not None and now - began >= duration:
                    break
                executor.spin_once(timeout_sec=0.05)
                recorder.collect()
                now = time.monotonic()
                if now - flushed >= FLUSH_S:
                    writer.flush()
                    flushed = now
                if not silence_checked and now - began >= wait_s:
                    silence_checked = True
                    if recorder.taken == 0:
                        _warn_silence(recorder, wait_s)
                if args.all and now - discovered >= DISCOVERY_S:
                    _add_new_topics(node, recorder, writer)
                    discovered = now
                if not quiet and now - progressed >= PROGRESS_S:
                    total = sum(writer.counts.values())
                    print(f'\rrecording: {now - began:.0f} s, {total} messages',
                          end='', file=sys.stderr, flush=True)
                    progressed = now
                time.sleep(BATCH_S)
            recorder.finish()
        finally:
            if not quiet:
                print('\r\033[K', end='', file=sys.stderr, flush=True)
        wall = time.monotonic() - began
        writer.close()
    except OSError as exc:
        try:
            writer.abort()
        except Exception:              # the storage is broken already: nothing more to keep
            pass
        raise CommandError(f'--out {args.out!r}: cannot write the bag, stopped after '
                           f'{sum(writer.counts.values())} messages (DIR holds them without '
                           f'metadata.yaml): {exc.strerror or exc}') from None
    print(format_report(recorder, dict(writer.counts), wall, os.path.join(args.out, ''),
                        args.storage))
    return 0


def _warn_silence(recorder, wait_s: float) -> None:
    """Say that ``wait_s`` s of recording brought no message at all.

    The publishers may publish nothing (a node that has not started its
    passages); or the middleware matched the subscriptions and delivers
    nothing, which Fast DDS's shared memory can do after a process on the
    domain was killed (docs/OUTPUTS.md).
    """
    matched = sum(t.sub.get_publisher_count() for t in recorder.topics.values())
    _warn(f'nothing received in the first {wait_s:g} s (--wait) although '
          f'{matched} publisher(s) matched: they publish nothing, or the middleware '
          'delivers nothing (Fast DDS shared memory after a killed process?); still recording')


def _add_new_topics(node, recorder, writer) -> None:
    """``--all``: subscribe to the topics that got a publisher since the last look."""
    own = _own(node)
    skip = set(recorder.topics) | recorder.skipped
    for topic, (msgtype, publishers) in sorted(_graph_topics(node, own, skip).items()):
        cls, reason = _recordable(recorder.store, topic, msgtype)
        if cls is None:
            _warn(reason + '; not recorded')
            recorder.skipped.add(topic)
            continue
        recorder.add(topic, msgtype, cls, publishers)


def add_record_live(subparsers) -> None:
    """Register ``record-live``."""
    p = subparsers.add_parser(
        'record-live', help='record the running node (or any ROS graph) into a rosbag2 bag',
        description='Subscribe to the running node track_sim (its /clock and sample topics '
                    'in the root namespace), to the TOPICs named, or to every topic (--all), '
                    'and write what arrives as a ROS 2 Jazzy bag into DIR until SIGINT or '
                    'SIGTERM or --duration; then report the messages per topic and any '
                    'stamps missing from their grid.')
    p.add_argument('topics', metavar='TOPIC', nargs='*',
                   help="topic to record (default: the node's /clock and sample topics, "
                        "with a wagon's axle_k/ topics and a train's wheel slots); a "
                        'relative name is taken in the root namespace')
    p.add_argument('--all', action='store_true',
                   help='record every topic with a publisher (hidden ones excepted, as '
                        'ros2 bag), also those that appear later')
    p.add_argument('--out', metavar='DIR', required=True, help='bag directory to write')
    p.add_argument('--force', action='store_true',
                   help='replace DIR if it holds a bag (never the working directory or a '
                        'parent of it, / or $HOME)')
    p.add_argument('--duration', metavar='S',
                   help='stop after S seconds of wall time (from the subscriptions matching '
                        'and, with --use-sim-time, the first /clock tick)')
    p.add_argument('--storage', choices=STORAGES, default='mcap',
                   help='storage plugin of the bag (default mcap, as Jazzy)')
    p.add_argument('--wait', metavar='S',
                   help=f'wait up to S seconds for the topics to appear (default '
                        f'{DEFAULT_WAIT_S:g})')
    p.add_argument('--depth', metavar='N',
                   help="keep-last depth of the subscriptions (default 5 s of the node's "
                        'samples: 10000)')
    p.add_argument('--use-sim-time', action='store_true',
                   help='receive times from /clock (default: the system clock)')
    p.add_argument('--quiet', action='store_true', help='no progress line')
    p.set_defaults(handler=record_live_command)
