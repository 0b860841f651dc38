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

"""A detector plugged in live: the example detector node and ``wheelflat-sim score-live``.

One day of three one-wagon trains (sound, an 80 mm flat, sound and empty) on a node in
this process (``sensor_model: daq``, as fast as it goes), with the example detector
(``examples/flat_detector_node.py``) beside it, and two live scores of it: the command in
a child process, as a user runs it, on the detector's detections; and the command in this
process on a fake detector's, which passes the example's on without one wheel and with one
of a train that never passed.  ROS-free, :class:`LiveScore`'s tallies on their own, and
the command's refusals of bad input.
"""

import contextlib
import importlib.util
import io
import json
import os
import re
import signal
import sys
import threading

import pandas as pd
import pytest

import harness

rclpy = pytest.importorskip('rclpy')

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from wheelflat_ros.analysis.live_scoring import Entry, LiveScore  # noqa: E402
from wheelflat_ros.commands.main import main  # noqa: E402
from wheelflat_ros.commands.score_live import final_summary  # noqa: E402
from wheelflat_ros.node.sim_node import TrackSimNode  # noqa: E402

NS = f'/wheelflat_score_live_{os.getpid()}'
EXAMPLE = os.path.join(harness.ROOT, 'examples', 'flat_detector_node.py')
TRAINS = 3
AXLES = 4                                # each train is one four-axle wagon
#: The fake detector leaves out this wheel and adds one of this train, which never passes.
SKIPPED = (1, 1, 3)
INVENTED = (1000, 1, 1)
#: The scores compared with the offline scorer's.
NUMBERS = ('wheels', 'flatted', 'sound', 'roc_auc', 'threshold', 'false_alarms',
           'achieved_false_alarm_rate', 'detected', 'detection_rate', 'by_flat_length',
           'by_speed')


def load_example():
    """Import examples/flat_detector_node.py by its path."""
    spec = importlib.util.spec_from_file_location('flat_detector_node', EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def values(status):
    return {kv.key: kv.value for kv in status.values}


class Listener(Node):
    """Keeps the reports, both detectors' detections and the live scores' diagnostics."""

    TOPICS = ('site/passage_report', 'detections', 'fake_detections', 'score_live/diagnostics')

    def __init__(self, context):
        super().__init__('listener', namespace=NS, context=context)
        self.lock = threading.Lock()
        self.msgs = {topic: [] for topic in self.TOPICS}
        for topic in self.TOPICS:
            qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
            if topic == 'site/passage_report':
                qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
            self.create_subscription(DiagnosticArray, topic, self._keep(topic), qos)

    def _keep(self, topic):
        def keep(msg):
            with self.lock:
                self.msgs[topic].append(msg)
        return keep

    def take(self, topic):
        with self.lock:
            return list(self.msgs[topic])


class FakeDetector(Node):
    """Passes the example's detections on to fake_detections, one wheel less, one invented."""

    def __init__(self, context):
        super().__init__('fake_detector', namespace=NS, context=context)
        self.out = self.create_publisher(DiagnosticArray, 'fake_detections', 10)
        self.create_subscription(DiagnosticArray, 'detections', self._pass_on, 10)

    def _pass_on(self, msg):
        out = DiagnosticArray(header=msg.header)
        for status in msg.status:
            v = values(status)
            if (int(v['train']), int(v['car']), int(v['axle'])) != SKIPPED:
                out.status.append(status)
        if int(values(msg.status[0])['train']) == SKIPPED[0]:
            train, car, axle = INVENTED
            out.status.append(DiagnosticStatus(name='invented', values=[
                KeyValue(key='train', value=str(train)), KeyValue(key='car', value=str(car)),
                KeyValue(key='axle', value=str(axle)), KeyValue(key='score', value='1.0')]))
        self.out.publish(out)


def write_day(root):
    """Write the three trains' timetable into ``root``; return its path."""
    (root / 'sound.yaml').write_text(
        'vehicles:\n  - {type: wagon, axle_flat_lengths_mm: [0, 0, 0, 0]}\n')
    (root / 'flatted.yaml').write_text(
        'vehicles:\n  - {type: wagon, axle_flat_lengths_mm: [0, 80, 0, 0]}\n')
    (root / 'empty.yaml').write_text(
        'vehicles:\n  - {type: wagon, load: empty, axle_flat_lengths_mm: [0, 0, 0, 0]}\n')
    (root / 'day.yaml').write_text(
        'trains:\n'
        '  - {consist: sound.yaml, speed_kmh: 100, headway_s: 0.3}\n'
        '  - {consist: flatted.yaml, speed_kmh: 100, headway_s: 0.3}\n'
        '  - {consist: empty.yaml, speed_kmh: 80, headway_s: 0.3}\n')
    return root / 'day.yaml'


def score_live_args(topic, out):
    return ['score-live', '--namespace', NS, '--detections', topic, '--trains', str(TRAINS),
            '--grace', '30', '--out', str(out), '--json']


@pytest.fixture(scope='module')
def day(tmp_path_factory):
    """Play the day; return what the listener heard and both live scores' results."""
    root = tmp_path_factory.mktemp('score_live')
    timetable = write_day(root)
    child = harness.Process([sys.executable, '-m', 'wheelflat_ros.commands']
                            + score_live_args('detections', root / 'live'))
    context = rclpy.Context()
    rclpy.init(context=context)
    overrides = {'vehicle_model': 'train', 'timetable_file': str(timetable),
                 'sensor_model': 'daq', 'sample_rate_hz': 2000.0, 'real_time_factor': 0.0,
                 'marker_rate_hz': 0.0}
    node = TrackSimNode(namespace=NS, context=context,
                        cli_args=['--ros-args', '-r', f'/clock:={NS}/clock', '-r',
                                  f'/diagnostics:={NS}/diagnostics'],
                        parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])
    detector = load_example().FlatDetector(namespace=NS, context=context)
    listener = Listener(context)
    fake = FakeDetector(context)
    executors = [SingleThreadedExecutor(context=context) for _ in range(2)]
    executors[0].add_node(node)
    executors[0].add_node(listener)
    executors[0].add_node(fake)
    executors[1].add_node(detector)          # a thread of its own, as a process of its own
    threads = [threading.Thread(target=e.spin, daemon=True) for e in executors]
    for thread in threads:
        thread.start()

    def start_when_heard():
        """Start the node once both live scores listen (the child takes a few seconds)."""
        def listening():
            if child.proc.poll() is not None:
                return True
            return (listener.count_subscribers(f'{NS}/site/passage_report') >= 3
                    and listener.count_subscribers(f'{NS}/detections') >= 3
                    and listener.count_subscribers(f'{NS}/fake_detections') >= 1)
        harness.wait_for(listening, 120.0, 'the live scores to subscribe', fail=False)
        node.start()

    starter = threading.Thread(target=start_when_heard, daemon=True)
    starter.start()
    stdout = io.StringIO()
    # a node that never reports would hold the command for ever: SIGINT ends it (and the test
    # then fails on how it ended)
    watchdog = threading.Timer(240.0, os.kill, (os.getpid(), signal.SIGINT))
    try:
        watchdog.start()
        with contextlib.redirect_stdout(stdout):
            fake_status = main(score_live_args('fake_detections', root / 'fake'))
        watchdog.cancel()
        child.proc.wait(timeout=120.0)
        child.join_readers()
        harness.wait_for(lambda: sum(msg.status[0].message.startswith('final') for msg in
                                     listener.take('score_live/diagnostics')) >= 2,
                         30.0, "both live scores' final counts on score_live/diagnostics")
        return {'root': root, 'child': child, 'fake_status': fake_status,
                'fake_stdout': stdout.getvalue(),
                'msgs': {topic: listener.take(topic) for topic in Listener.TOPICS}}
    finally:
        watchdog.cancel()
        child.kill()
        node.stop()
        for executor in executors:
            executor.shutdown(timeout_sec=10.0)
        for thread in threads:
            thread.join(timeout=10.0)
        for n in (node, detector, listener, fake):
            n.destroy_node()
        rclpy.try_shutdown(context=context)


@pytest.fixture(scope='module')
def live(day):
    """Return the JSON summary of the child's score-live, after its exit status 0."""
    child = day['child']
    assert child.proc.returncode == 0, child.stderr
    assert 'Traceback' not in child.stderr
    return json.loads(child.stdout)


@pytest.fixture(scope='module')
def faked(day):
    """Return the JSON summary of the fake detector's score-live (in this process), status 0."""
    assert day['fake_status'] == 0
    summary = json.loads(day['fake_stdout'])
    assert summary['ended'] == 'trains'
    return summary


def offline(capsys, out, split='test'):
    """Return (status, the JSON) of ``wheelflat-sim score out out/detections.csv``."""
    capsys.readouterr()
    status = main(['score', str(out), str(out / 'detections.csv'), '--split', split,
                   '--json'])
    captured = capsys.readouterr()
    return status, (json.loads(captured.out) if status == 0 else captured.err)


# -- the example detector ------------------------------------------------------------

def test_the_detector_scores_every_wheel_of_every_train(day):
    reports = day['msgs']['site/passage_report'][:TRAINS]
    detections = day['msgs']['detections'][:TRAINS]
    assert len(reports) == len(detections) == TRAINS
    for number, (report, found) in enumerate(zip(reports, detections)):
        wheels = [values(s) for s in report.status[1:]]
        scored = [values(s) for s in found.status]
        assert [(w['train'], w['car'], w['axle']) for w in wheels] == \
            [(d['train'], d['car'], d['axle']) for d in scored] == \
            [(str(number), '1', str(a)) for a in range(1, AXLES + 1)]
        for wheel, detection in zip(wheels, scored):
            assert {'train', 'car', 'axle', 'score'} <= set(detection)
            # the site's own detector, from the same peak-hold samples and gate
            assert float(detection['score']) == pytest.approx(float(wheel['peak_load_kN']),
                                                              rel=1e-5)
            assert detection['samples'] == wheel['samples']


def test_the_flat_scores_highest(day):
    scored = {(int(v['train']), int(v['car']), int(v['axle'])): float(v['score'])
              for msg in day['msgs']['detections'][:TRAINS] for v in map(values, msg.status)}
    assert max(scored, key=scored.get) == (1, 1, 2)


def test_ctrl_c_ends_the_example_cleanly():
    proc = harness.Process([sys.executable, EXAMPLE, '--namespace', f'{NS}_alone'])
    context = rclpy.Context()
    rclpy.init(context=context)
    probe = Node('probe', context=context)
    try:
        harness.wait_for(lambda: proc.proc.poll() is not None or
                         ('flat_detector', f'{NS}_alone') in probe.get_node_names_and_namespaces(),
                         60.0, 'the example node in the graph')
        assert proc.end(signal.SIGINT) == 0, proc.stderr
        assert 'Traceback' not in proc.stderr
    finally:
        proc.kill()
        probe.destroy_node()
        rclpy.try_shutdown(context=context)


# -- score-live ----------------------------------------------------------------------

def test_the_live_score_counts_every_wheel_that_passed(live):
    assert live['ended'] == 'trains'
    assert live['trains'] == TRAINS and live['train_numbers'] == list(range(TRAINS))
    assert live['wheels'] == live['scored'] == TRAINS * AXLES
    assert live['flatted'] == 1
    assert (live['missing'], live['unknown'], live['duplicates'], live['malformed']) == \
        (0, 0, 0, 0)
    assert live['scores']['roc_auc'] == 1.0 and live['scores']['detection_rate'] == 1.0


def test_the_live_score_prints_and_publishes_a_line_per_train(day, live):
    lines = [line for line in day['child'].err if line.startswith('train ')]
    assert [line.split(':')[0] for line in lines] == [f'train {k}' for k in range(TRAINS)]
    assert f'{TRAINS} trains, {TRAINS * AXLES} wheels (1 flatted), ROC AUC 1.0000, ' \
        '0 detections missing, 0 of wheels that never passed' in lines[-1]
    finals = [values(msg.status[0]) for msg in day['msgs']['score_live/diagnostics']
              if msg.status[0].message.startswith('final')]
    assert {(v['wheels'], v['missing'], v['unknown']) for v in finals} == \
        {(str(TRAINS * AXLES), '0', '0'), (str(TRAINS * AXLES), '1', '1')}


def test_the_live_score_is_the_offline_score_of_its_out_dir(day, live, capsys):
    out = day['root'] / 'live'
    assert sorted(os.listdir(out)) == ['detections.csv', 'missed.csv', 'score_live.json',
                                       'wheels.parquet']
    wheels = pd.read_parquet(out / 'wheels.parquet')
    assert len(wheels) == TRAINS * AXLES and set(wheels['split']) == {'test'}
    status, scored = offline(capsys, out)
    assert status == 0
    assert {k: scored[k] for k in NUMBERS} == {k: live['scores'][k] for k in NUMBERS}
    assert json.loads((out / 'score_live.json').read_text()) == live


def test_a_missing_and_an_unknown_detection_are_counted(faked):
    assert faked['wheels'] == TRAINS * AXLES and faked['scored'] == TRAINS * AXLES - 1
    assert faked['missing'] == 1 and faked['missing_wheels'] == [
        dict(zip(('train', 'car', 'axle'), SKIPPED))]
    assert faked['unknown'] == 1 and faked['unknown_detections'] == [
        dict(zip(('train', 'car', 'axle'), INVENTED), score=1.0)]
    assert faked['scores']['wheels'] == TRAINS * AXLES - 1        # the missing one left out


def test_the_fake_score_is_the_offline_score_of_the_wheels_scored(day, faked, capsys):
    out = day['root'] / 'fake'
    wheels = pd.read_parquet(out / 'wheels.parquet')
    assert len(wheels) == TRAINS * AXLES - 1 and set(wheels['split']) == {'test'}
    missed = pd.read_csv(out / 'missed.csv')
    assert [tuple(r) for r in missed[['train', 'car', 'axle']].to_numpy()] == [SKIPPED]
    status, scored = offline(capsys, out)
    assert status == 0
    assert {k: scored[k] for k in NUMBERS} == {k: faked['scores'][k] for k in NUMBERS}


# -- the tallies, ROS-free -------------------------------------------------------------

def report(train, axles=AXLES, flat_axle=None):
    """Return the entries of a one-wagon train's report."""
    head = Entry(f'wheel impact load detector: train {train}', 'OK', {'train': str(train)})
    return [head] + [Entry(f'wheel impact load detector: car 1 axle {a}', 'OK', {
        'train': str(train), 'car': '1', 'axle': str(a), 'axle_in_train': str(a),
        'load': 'loaded', 'flat_length_mm': '80' if a == flat_axle else '0',
        'peak_load_kN': '100', 'truth_speed_kmh': '100'}) for a in range(1, axles + 1)]


def detection(train, car, axle, score='1.5'):
    return Entry('d', 'OK', {'train': str(train), 'car': str(car), 'axle': str(axle),
                             'score': score})


def test_detections_before_their_report_are_matched_when_it_comes():
    score = LiveScore()
    assert score.add_detections([detection(0, 1, a) for a in range(1, 5)]) == []
    assert score.counts()['waiting'] == 4
    assert score.add_report(report(0)) == [0]                  # complete: settled at once
    assert score.counts()['scored'] == 4 and score.missing() == []


def test_a_train_settles_at_the_next_report_with_its_missing_wheels():
    score = LiveScore()
    score.add_report(report(0))
    assert score.add_detections([detection(0, 1, a) for a in (1, 2, 4)]) == []
    assert score.missing() == []                                # not settled yet
    assert score.add_report(report(1, flat_axle=2)) == [0]
    assert score.missing() == [(0, 1, 3)]
    assert 'train 0: 2 trains, 8 wheels (1 flatted), ROC AUC -, 1 detections missing' \
        in score.line(0)
    score.add_detections([detection(0, 1, 3)])                 # late: still counts
    assert score.missing() == []


def test_detections_of_wheels_that_never_passed_twice_or_malformed_are_counted():
    score = LiveScore()
    score.add_report(report(0))
    score.add_detections([detection(0, 2, 1), detection(0, 1, 1), detection(0, 1, 1, '9'),
                          detection(0, 1, 'x'), detection(0, 1, 2, 'nan'),
                          Entry('d', 'OK', {'train': '0'})])
    score.add_detections([detection(7, 1, 1)])                 # a train not reported yet
    c = score.counts()
    assert (c['unknown'], c['duplicates'], c['malformed'], c['waiting']) == (1, 1, 3, 1)
    score.finish()
    assert score.counts()['unknown'] == 2 and score.scores[(0, 1, 1)] == 1.5
    assert score.missing() == [(0, 1, 2), (0, 1, 3), (0, 1, 4)]


def test_trains_outside_the_window_are_left_out_not_unknown():
    score = LiveScore()
    score.add_report(report(5))
    score.add_detections([detection(4, 1, 1)])                 # passed before the start
    score.close()
    assert score.add_report(report(6)) == []                    # after the end: not taken
    score.add_detections([detection(6, 1, 1)])
    score.finish()
    c = score.counts()
    assert (c['trains'], c['before_start'], c['after_end'], c['unknown']) == (1, 1, 1, 0)


def test_the_documented_keys_are_the_summarys():
    """Every key of score-live's JSON is in BENCHMARK.md's table of keys, and no other."""
    with open(os.path.join(harness.ROOT, 'docs', 'BENCHMARK.md'), encoding='utf-8') as stream:
        section = stream.read().split('\n## A detector plugged in live\n', 1)[1]
    table = section.split('`--json` one object:', 1)[1].split('\n\n', 2)[1]
    documented = set()
    for line in table.splitlines()[2:]:
        documented |= set(re.findall(r'`(\w+)`', line.split('|')[1]))
    score = LiveScore()
    score.add_report(report(0, flat_axle=2))
    score.add_detections([detection(0, 1, a, '9' if a == 2 else '1')
                          for a in range(1, AXLES + 1)])
    summary = final_summary(score, '/', '/detections', 'trains', 0)
    assert summary['scores']['roc_auc'] == 1.0
    assert documented == set(summary)


# -- bad input -----------------------------------------------------------------------

@pytest.mark.parametrize('args, named', [
    (['--detections', 'bad name'], '--detections'),
    (['--detections', 'd', '--namespace', '1site'], '--namespace'),
    (['--detections', 'd', '--trains', '0'], '--trains'),
    (['--detections', 'd', '--duration', 'soon'], '--duration'),
    (['--detections', 'd', '--false-alarm-rate', '1.5'], '--false-alarm-rate'),
    (['--detections', 'd', '--grace', '-1'], '--grace'),
    (['--detections', 'd', '--trains', '2', '--duration', '5'], 'not allowed with'),
    ([], '--detections'),
])
def test_bad_input_is_one_line_and_status_2(args, named, capsys, tmp_path):
    status = main(['score-live', '--out', str(tmp_path / 'out')] + args)
    harness.refused(capsys, status, named)
    assert not (tmp_path / 'out').exists()
