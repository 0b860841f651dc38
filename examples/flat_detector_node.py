#!/usr/bin/env python3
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

"""A wheel-flat detector node to copy: a score for every wheel of every train, live.

Run it beside ``track_sim`` (``vehicle_model: train``), in the node's namespace::

    python3 examples/flat_detector_node.py --namespace /site_a
    python3 examples/flat_detector_node.py --ros-args -r __ns:=/site_a

It works in three steps; the third is the place for a detector of your own.

1. **Collect** (:meth:`FlatDetector._take`): every sample of the passing train, by its
   stamp: the site's force channels (``track/shear_bridges_peak`` and
   ``track/sleepers_peak``, the peak-hold channels of ``sensor_model: daq``; without them
   ``track/shear_bridges`` and ``track/sleepers``), which wheel of the train each wheel slot
   holds (``train/wheel_slots``: ``slot_K/axle_in_train``, 0 an empty slot, ``slot_K/car``,
   ``slot_K/axle``) and where each slot's wheel is (``wheel/state`` for slot 1,
   ``axle_K/state`` for slot K: ``wheel_position``, and ``passage_index``, the train's
   number in the day).
2. **Notice the train's end** (:meth:`FlatDetector._check_trains`): the site's topics have
   been taken ``quiet_s`` of simulated time past the train's latest wheel sample (the quiet
   track after it), or up to a later train's first wheel; or no wheel sample has come for
   ``idle_s`` of wall time (the node stopped).
3. **Score and publish** (:func:`wheel_scores`, :meth:`FlatDetector._finish`).  The score
   here is the differential-shear peak wheel load, as the site's own detector computes it
   (docs/OUTPUTS.md, "The site's report"): for two neighbouring bridges a < b with one
   instrumented sleeper j between them, P = S_a - S_b + F_j while the wheel's centre is
   between them; the score is the largest P, in kN.  One diagnostic_msgs/DiagnosticArray
   per train on ``detections``, one status per wheel front to back, its values ``train``,
   ``car``, ``axle``, ``score`` and ``samples`` (the samples that measured the wheel; with
   none the score is 0).

**The geometry** comes from the channels' names and one parameter of the node: crib k
(``crib_NN`` of the bridges) lies between sleepers k and k+1, its bridge at the crib's
centre, (k - 0.5) x spacing; instrumented sleeper j (``sleeper_NN``) is at (j - 1) x
spacing; the sleeper spacing is asked from the node's parameter service
(``sleeper_spacing_m`` of the node named by the parameter ``sim_node``, ``track_sim`` in
the same namespace by default).  Until it answers, the default of wheelflat_ros's parameter
table is used.  wheelflat_ros gives only that default and :func:`take_raw` (no solver).

**Keeping up.** The sample topics come at 2 kHz each; an executor wake-up per message
costs more than a Python node can spare at that rate.  So the sample subscriptions sit on a
second node that no executor spins, and a timer takes whatever has queued every
:data:`TAKE_S` (``take_raw``: what the executor itself calls).  A subscription holds at most
some 5000 messages (2.5 s at 2 kHz): a detector that stalls longer loses samples.

A train already passing when the node starts is scored from the samples it saw.
``wheelflat-sim score-live --namespace /site_a --detections detections`` scores it live
(docs/BENCHMARK.md, "A detector plugged in live").  Ctrl-C ends it with status 0; the train
passing then is not published.
"""

import argparse
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rclpy.utilities import remove_ros_args
from sensor_msgs.msg import JointState
from wheelflat_ros import schema
from wheelflat_ros.compat import take_raw

#: The most wheel slots a train node has (6 wagons of 4 axles); the unused ones stay silent.
MAX_SLOTS = 4 * schema.MAX_WAGON_SLOTS
#: The site's force channels: (peak-hold topic, plain topic), of the bridges and of the cells.
BRIDGES = ('track/shear_bridges_peak', 'track/shear_bridges')
CELLS = ('track/sleepers_peak', 'track/sleepers')
SLOTS = 'train/wheel_slots'
#: Wall seconds between two takes of the queued samples.
TAKE_S = 0.02
SAMPLE_QOS = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)


def stamp_ns(msg) -> int:
    """Return a message's header stamp in integer nanoseconds."""
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def segments(crib_names, sleeper_names, spacing_m):
    """Return the bridge segments of the channels: each (x_a, x_b, bridge a, bridge b, sleeper j).

    A segment is two neighbouring bridges with exactly one instrumented sleeper between
    them; a, b and j index the channels of the bridges' and the cells' topics.
    """
    bridge_x = [(int(name.split('_')[1]) - 0.5) * spacing_m for name in crib_names]
    cell_x = [(int(name.split('_')[1]) - 1) * spacing_m for name in sleeper_names]
    out = []
    for a in range(len(bridge_x) - 1):
        inside = [j for j, x in enumerate(cell_x) if bridge_x[a] < x < bridge_x[a + 1]]
        if len(inside) == 1:
            out.append((bridge_x[a], bridge_x[a + 1], a, a + 1, inside[0]))
    return out


def wheel_scores(samples, segs):
    """Return {(car, axle): (score, samples measured)} of one train.  Your detector here.

    ``samples`` is a list of (bridge forces, cell forces, wheels) per stamp in order, the
    forces in N and ``wheels`` the (car, axle, x) of the train's wheels in the slots then.
    The score is the largest load P = S_a - S_b + F_j of the segment the wheel's centre
    is in, in kN (0 for a wheel never in one).
    """
    peaks = {}
    for shear, cells, wheels in samples:
        for car, axle, x in wheels:
            best, count = peaks.get((car, axle), (0.0, 0))
            for xa, xb, a, b, j in segs:
                if xa <= x < xb:
                    load = shear[a] - shear[b] + cells[j]
                    best, count = (load if count == 0 else max(best, load)), count + 1
                    break
            peaks[(car, axle)] = (best, count)
    return {wheel: (1e-3 * load, count) for wheel, (load, count) in peaks.items()}


class FlatDetector(Node):
    """The detector: collects a train's samples, scores its wheels, publishes the detections."""

    def __init__(self, **kwargs):
        super().__init__('flat_detector', **kwargs)
        sim_node = self.declare_parameter('sim_node', 'track_sim').value
        self.quiet_ns = int(self.declare_parameter('quiet_s', 0.2).value * 1e9)
        self.idle_ns = int(self.declare_parameter('idle_s', 2.0).value * 1e9)
        self.spacing_m = schema.lookup('sleeper_spacing_m').default
        self.site = {topic: {} for topic in BRIDGES + CELLS}   # topic: {stamp: forces}
        self.names = {}          # topic: the names of its channels
        self.slots = {}          # stamp: [(axle_in_train, car, axle) of each slot]
        self.wheels = {}         # stamp: (train, {slot: wheel_position})
        self.latest = {}         # topic: the latest stamp taken from it
        self.trains = {}         # the trains passing: {train: its latest wheel stamp}
        self.done = set()        # the trains published
        self.last_wheel_wall = 0
        # the sample subscriptions, on a node no executor spins (taken by _take)
        self.queues = Node('flat_detector_queues', context=self.context,
                           namespace=self.get_namespace(), start_parameter_services=False)
        self.subscriptions_taken = []
        for topic in BRIDGES + CELLS:
            self._subscribe(topic, self._on_site)
        self._subscribe(SLOTS, self._on_slots)
        for k in range(1, MAX_SLOTS + 1):
            self._subscribe('wheel/state' if k == 1 else f'axle_{k}/state', self._on_state)
        self.detections = self.create_publisher(DiagnosticArray, 'detections', 10)
        self.parameters = AsyncParameterClient(self, sim_node)
        self.ask_timer = self.create_timer(1.0, self._ask_spacing)
        self.create_timer(TAKE_S, self._take)

    def _subscribe(self, topic, handler):
        sub = self.queues.create_subscription(JointState, topic, lambda raw: None, SAMPLE_QOS,
                                              raw=True)
        self.subscriptions_taken.append((sub, topic, handler))

    def destroy_node(self):
        """Destroy the node and its node of queues."""
        self.queues.destroy_node()
        return super().destroy_node()

    # -- the geometry, from the simulator's parameters ------------------------------

    def _ask_spacing(self):
        if self.parameters.services_are_ready():        # else ask again in a second
            self.ask_timer.cancel()
            self.parameters.get_parameters(['sleeper_spacing_m'], callback=self._got_spacing)

    def _got_spacing(self, future):
        values = future.result().values if future.result() is not None else []
        value = parameter_value_to_python(values[0]) if values else None
        if isinstance(value, float):
            self.spacing_m = value
        self.get_logger().info(f'sleeper spacing {self.spacing_m:g} m'
                               + ('' if isinstance(value, float) else ' (the default)'))

    # -- 1. collect ----------------------------------------------------------------

    def _take(self):
        """Take every message queued on the sample subscriptions, then look for trains' ends."""
        for sub, topic, handler in self.subscriptions_taken:
            while (taken := take_raw(sub)) is not None:
                msg = deserialize_message(taken[0], JointState)
                if topic not in self.names:
                    self.names[topic] = list(msg.name)
                handler(topic, msg)
        self._check_trains()

    def _on_site(self, topic, msg):
        t = stamp_ns(msg)
        self.site[topic][t] = msg.effort
        self.latest[topic] = t
        if not self.trains and len(self.site[topic]) > 4000:     # quiet track: keep the last
            for old in list(self.site[topic])[:2000]:
                del self.site[topic][old]

    def _on_slots(self, topic, msg):
        column = {name: i for i, name in enumerate(self.names[topic])}
        t = stamp_ns(msg)
        self.slots[t] = [tuple(int(msg.position[column[f'slot_{k}/{label}']])
                               for label in ('axle_in_train', 'car', 'axle'))
                         for k in range(1, len(column) // 5 + 1)]
        self.latest[topic] = t

    def _on_state(self, topic, msg):
        names = self.names[topic]
        train = int(round(msg.position[names.index('passage_index')]))
        if train in self.done:
            return                              # a straggler of a train published
        slot = 0 if topic == 'wheel/state' else int(topic.split('/')[0].split('_')[1]) - 1
        t = stamp_ns(msg)
        self.wheels.setdefault(t, (train, {}))[1][slot] = \
            msg.position[names.index('wheel_position')]
        self.trains[train] = max(t, self.trains.get(train, t))
        self.last_wheel_wall = time.monotonic_ns()

    # -- 2. the train's end --------------------------------------------------------

    def _topics(self):
        """Return the bridges' and the cells' topic: the peak-hold ones once they have come."""
        return tuple(pair[0] if pair[0] in self.latest else pair[1] for pair in (BRIDGES, CELLS))

    def _check_trains(self):
        """Publish each train whose samples have all been taken.

        Each topic is a queue of its own, so one may lag another: a train has passed when
        the site's topics and the slots' have been taken past its latest wheel sample, by
        ``quiet_s`` of quiet track or up to a later train's first wheel.
        """
        idle = time.monotonic_ns() - self.last_wheel_wall > self.idle_ns
        taken = min(self.latest.get(topic, -1) for topic in self._topics() + (SLOTS,))
        for train, last in sorted(self.trains.items()):
            later = any(other > train for other in self.trains)
            if idle or taken >= last + (0 if later else self.quiet_ns):
                self._finish(train)

    # -- 3. score and publish ------------------------------------------------------

    def _finish(self, train):
        """Score ``train``, publish its detections and forget its samples."""
        last = self.trains.pop(train)
        self.done.add(train)
        bridges, cells = self._topics()
        segs = segments(self.names.get(bridges, []), self.names.get(cells, []),
                        self.spacing_m)
        samples, seen = [], set()
        for t in sorted(t for t, (number, _) in self.wheels.items() if number == train):
            positions = self.wheels.pop(t)[1]
            slots = self.slots.get(t, [])
            wheels = []                         # (car, axle, x) of the train's wheels at t
            for slot, x in positions.items():
                axle_in_train, car, axle = slots[slot] if slot < len(slots) else (0, 0, 0)
                if axle_in_train > 0:
                    wheels.append((car, axle, x))
                    seen.add((car, axle))
            if t in self.site[bridges] and t in self.site[cells]:
                samples.append((self.site[bridges][t], self.site[cells][t], wheels))
        for store in [self.slots] + list(self.site.values()):
            for t in [t for t in store if t <= last]:
                del store[t]
        scores = wheel_scores(samples, segs)
        out = DiagnosticArray()
        out.header.stamp.sec, out.header.stamp.nanosec = divmod(last, 1_000_000_000)
        for car, axle in sorted(seen):
            score, count = scores.get((car, axle), (0.0, 0))
            values = {'train': train, 'car': car, 'axle': axle, 'score': score,
                      'samples': count}
            out.status.append(DiagnosticStatus(
                level=DiagnosticStatus.OK, hardware_id='flat_detector',
                name=f'flat detector: train {train} car {car} axle {axle}',
                message=f'{score:.1f} kN', values=[KeyValue(key=key, value=str(value))
                                                   for key, value in values.items()]))
        self.detections.publish(out)
        best = max((score for score, _ in scores.values()), default=0.0)
        self.get_logger().info(f'train {train}: {len(out.status)} wheels, highest score '
                               f'{best:.1f} kN')


def main(argv=None):
    """Run the detector until Ctrl-C; return the exit status."""
    argv = sys.argv if argv is None else argv
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--namespace', help="the simulator's namespace, e.g. /site_a "
                        '(or --ros-args -r __ns:=/site_a)')
    args = parser.parse_args(remove_ros_args(argv)[1:])
    node = None
    try:
        rclpy.init(args=argv)
        node = FlatDetector(**({'namespace': args.namespace} if args.namespace else {}))
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass                                    # Ctrl-C: the train passing is not published
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
