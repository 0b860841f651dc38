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

"""``wheelflat-sim score-live``: a detector running beside the node, scored train by train.

The command subscribes to the site's report ``NS/site/passage_report`` (the truth of
every wheel that passed) and to the detector's detections (``--detections TOPIC``, a
relative name taken in the namespace), matches them by (train, car, axle) and keeps a
running score (:mod:`wheelflat_ros.analysis.live_scoring`; the ROS side
:mod:`wheelflat_ros.node.score_live`).  Each settled train prints one line and publishes
it on ``NS/score_live/diagnostics``.  It ends after ``--trains N`` reports, after
``--duration S`` of wall time, or on SIGINT or SIGTERM (status 0 all three), gives the
detector ``--grace`` seconds for the detections still due (not after a signal), and prints
the final summary: the tallies and the offline scorer's numbers on the wheels with a
detection, as text or, with ``--json``, one JSON object.  ``--out DIR`` writes
``wheels.parquet``, ``detections.csv`` and ``score_live.json`` into DIR, staged
(:func:`write_staged`), so that ``wheelflat-sim score DIR DIR/detections.csv --split test``
gives the same numbers.  Every option is checked before ROS starts: bad input is one line
and exit status 2.
"""

import json
import os
import sys
from typing import Any, Dict

from .common import (check_out_dir, CommandError, parse_count, parse_namespace,
                     parse_seconds, PROG, UsageError, write_staged)
from .place import StopSignals
from .score import parse_false_alarm_rate

#: Default seconds given to the detector after the end for the detections still due.
DEFAULT_GRACE_S = 5.0
#: Default seconds after which a topic without a publisher gets a warning.
DEFAULT_WAIT_S = 10.0
#: The files of ``--out DIR``.
WHEELS_FILE, DETECTIONS_FILE, SUMMARY_FILE = 'wheels.parquet', 'detections.csv', 'score_live.json'
MISSED_FILE = 'missed.csv'
#: What the command ended on, in words.
ENDED = {'trains': 'the trains given', 'duration': 'the duration', 'stopped': 'a signal'}


def detections_topic(text: str, namespace: str) -> str:
    """Return ``--detections`` fully qualified (relative: in ``namespace``); UsageError if bad."""
    from rclpy.exceptions import InvalidTopicNameException
    from rclpy.validate_full_topic_name import validate_full_topic_name
    full = text if text.startswith('/') else namespace + text
    try:
        validate_full_topic_name(full)
    except InvalidTopicNameException as exc:
        reason = str(exc).strip().splitlines()[0].rstrip(':')   # rcl adds the name, a caret
        raise UsageError(f"--detections: got {text!r}, not a valid topic name "
                         f"({reason.replace('Invalid topic name: ', '')})") from None
    return full


def _warn(text: str) -> None:
    print(f'{PROG}: warning: {text}', file=sys.stderr, flush=True)


def score_live_command(args) -> int:
    """``wheelflat-sim score-live``: check the options, score until the end, print, write."""
    namespace = parse_namespace('--namespace', args.namespace)
    topic = detections_topic(args.detections, namespace)
    trains = parse_count('--trains', args.trains, 1)
    duration = parse_seconds('--duration', args.duration)
    grace = parse_seconds('--grace', args.grace, DEFAULT_GRACE_S)
    wait = parse_seconds('--wait', args.wait, DEFAULT_WAIT_S)
    rate = parse_false_alarm_rate(args.false_alarm_rate)
    out = check_out_dir(args.out) if args.out is not None else None
    from ..analysis.live_scoring import LiveScore
    score = LiveScore(rate)
    stream = sys.stderr if args.json else sys.stdout

    def on_line(line: str) -> None:
        if not args.quiet:
            print(line, file=stream, flush=True)

    with StopSignals() as signals:
        def stop() -> bool:
            return signals.received is not None

        before, reason = _listen(namespace, topic, score, on_line, stop, trains, duration,
                                 grace, wait)
        summary = final_summary(score, namespace, topic, reason, before)
        text = json.dumps(summary, indent=2, allow_nan=False)
        print(text if args.json else '\n'.join(summary_text(summary)), flush=True)
        if out is not None:                 # after the summary: a failed write loses nothing
            names = _write(out, args.out, score, text)
            print(f"\n{'written':<24}{os.path.join(args.out, '')}: {', '.join(names)}",
                  file=stream)
    return 0


def final_summary(score, namespace: str, topic: str, reason: str,
                  reports_before_start: int) -> Dict[str, Any]:
    """Return the final summary: what was scored, how it ended, the score's numbers."""
    return dict({'namespace': namespace.rstrip('/') or '/',
                 'report_topic': namespace + 'site/passage_report',
                 'detections_topic': topic, 'ended': reason,
                 'false_alarm_rate': score.false_alarm_rate,
                 'reports_before_start': reports_before_start}, **score.summary())


def _listen(namespace, topic, score, on_line, stop, trains, duration, grace, wait):
    """Start ROS, run the score's node until the end; return (reports before start, why)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from ..node.score_live import run, ScoreLiveNode
    context = rclpy.Context()
    node = executor = None
    try:
        try:
            rclpy.init(args=[PROG], context=context,
                       signal_handler_options=SignalHandlerOptions.NO)
            node = ScoreLiveNode(score, topic, on_line, _warn, context=context,
                                 namespace=namespace.rstrip('/') or '/',
                                 start_parameter_services=False, enable_rosout=False)
        except Exception as exc:       # rcl's RCLError: a bad ROS_DOMAIN_ID, no middleware
            raise CommandError(f'cannot start ROS: {exc}') from None
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        reason = run(executor, node, stop, trains, duration, grace, wait)
        return node.reports_before_start, reason
    finally:
        if executor is not None:
            executor.shutdown(timeout_sec=0.5)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=context)


def _write(out: str, given: str, score, text: str) -> list:
    """Write the wheel table, the detections and the summary into ``out``, staged."""
    wheels, detections, missed = score.tables()

    def write(tmp: str):
        wheels.to_parquet(os.path.join(tmp, WHEELS_FILE), index=False)
        exact = detections.assign(score=[repr(float(v)) for v in detections['score']])
        exact.to_csv(os.path.join(tmp, DETECTIONS_FILE), index=False)
        missed.to_csv(os.path.join(tmp, MISSED_FILE), index=False)
        with open(os.path.join(tmp, SUMMARY_FILE), 'w', encoding='utf-8') as stream:
            stream.write(text + '\n')
        return [WHEELS_FILE, DETECTIONS_FILE, MISSED_FILE, SUMMARY_FILE]
    try:
        return write_staged(out, write)
    except OSError as exc:
        raise CommandError(f'--out {given!r}: cannot write the score: '
                           f'{exc.strerror or exc}') from None


def _wheels_text(wheels) -> str:
    shown = ', '.join(f"train {w['train']} car {w['car']} axle {w['axle']}" for w in wheels[:3])
    return shown + (f' and {len(wheels) - 3} more' if len(wheels) > 3 else '')


def summary_text(s: Dict[str, Any]) -> list:
    """Return the final summary of score-live as lines of text."""
    from ..analysis.scoring import summary_lines
    numbers = ', '.join(str(t) for t in s['train_numbers'][:10])
    more = ', ...' if len(s['train_numbers']) > 10 else ''
    rows = [('score-live', f"{s['detections_topic']} against {s['report_topic']}; ended on "
                           f"{ENDED[s['ended']]}"),
            ('trains', f"{s['trains']}" + (f' ({numbers}{more})' if numbers else '')),
            ('wheels passed', f"{s['wheels']} ({s['flatted']} flatted)"),
            ('detections', f"{s['scored']} of wheels that passed, {s['missing']} missing, "
                           f"{s['unknown']} of wheels that never passed")]
    if s['missing']:
        rows.append(('missing', _wheels_text(s['missing_wheels'])))
    if s['unknown']:
        rows.append(('never passed', _wheels_text(s['unknown_detections'])))
    left = [f'{s[k]} {k.replace("_", " ")}' for k in ('duplicates', 'malformed')
            if s[k]]
    for key, what in (('before_start', 'before the start'), ('after_end', 'after the end')):
        if s[key]:
            left.append(f'{s[key]} detections of trains {what}')
    if s['reports_before_start']:
        left.append(f"{s['reports_before_start']} reports from before the start")
    if left:
        rows.append(('left out', ', '.join(left)))
    lines = [f'{label:<24}{value}' for label, value in rows]
    if s['scores'] is None:
        return lines + ['', 'no wheel with a detection: nothing to score']
    if s['missing']:
        lines.append(f"{'':<24}the numbers below leave out the {s['missing']} wheels without "
                     'a detection')
    return lines + [''] + summary_lines(s['scores'])


def add_score_live(subparsers) -> None:
    """Register ``score-live``."""
    p = subparsers.add_parser(
        'score-live', help="score a detector node live against the running node's reports",
        description="Subscribe to the running node's site report (NS/site/passage_report: "
                    "the truth of every wheel that passed) and to a detector's detections "
                    '(a diagnostic_msgs/DiagnosticArray per train, a status per wheel with '
                    'the values train, car, axle and score), match them by wheel, print a '
                    'line per train and the final scores (docs/BENCHMARK.md, "A detector '
                    'plugged in live").')
    p.add_argument('--detections', metavar='TOPIC', required=True,
                   help='the detections topic (a relative name is taken in the namespace)')
    p.add_argument('--namespace', metavar='NS', default='/',
                   help="the node's namespace (default /)")
    end = p.add_mutually_exclusive_group()
    end.add_argument('--trains', metavar='N', help='end after N trains reported')
    end.add_argument('--duration', metavar='S', help='end after S seconds of wall time')
    p.add_argument('--grace', metavar='S',
                   help=f'after the end, wait up to S seconds for the detections still due '
                        f'(default {DEFAULT_GRACE_S:g})')
    p.add_argument('--wait', metavar='S',
                   help=f'warn when a topic has no publisher after S seconds (default '
                        f'{DEFAULT_WAIT_S:g})')
    p.add_argument('--false-alarm-rate', metavar='R', default='0.01',
                   help='the largest fraction of sound wheels that may alarm at the threshold, '
                        'in (0, 1) (default 0.01)')
    p.add_argument('--out', metavar='DIR',
                   help=f'also write {WHEELS_FILE}, {DETECTIONS_FILE} and {SUMMARY_FILE} '
                        'into DIR')
    p.add_argument('--json', action='store_true',
                   help='print the final summary as one JSON object (the lines per train go '
                        'to stderr)')
    p.add_argument('--quiet', action='store_true', help='no line per train')
    p.set_defaults(handler=score_live_command)
