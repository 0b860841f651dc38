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

"""``wheelflat-sim monitor``: a live terminal view of a running node.

The view and its subscriptions are :mod:`wheelflat_ros.node.monitor`; this
is the command around them: ``--namespace`` and ``--wait`` checked, ``q``
read from the terminal, SIGINT and SIGTERM caught.  ``q`` or Ctrl-C quits
(status 0); with no node found within ``--wait`` seconds it ends with one
line (status 1).
"""

import math
import os
import select
import sys

from .common import CommandError, parse_namespace, PROG, UsageError
from .place import StopSignals

#: Default seconds to wait for the node before giving up.
DEFAULT_WAIT_S = 10.0


def add_monitor(subparsers) -> None:
    """Register ``monitor``."""
    p = subparsers.add_parser(
        'monitor', help='a live terminal view of the running node',
        description='Show the running node track_sim live in the terminal: its contact force '
                    'and a pad force as sparklines of the last seconds, its real-time factors, '
                    "its line per passage, the site's last report and its parameters.  "
                    'q or Ctrl-C quits.')
    p.add_argument('--namespace', metavar='NS', default='/',
                   help="the node's namespace (default /, as `make run` starts it)")
    p.add_argument('--wait', metavar='S',
                   help=f'seconds to wait for the node before giving up (default '
                        f'{DEFAULT_WAIT_S:g}; 0 waits for ever)')
    p.set_defaults(handler=_run)


def _wait_seconds(text) -> float:
    """Return --wait's seconds (0: for ever), or raise UsageError naming what is allowed."""
    if text is None:
        return DEFAULT_WAIT_S
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value >= 0.0):
        raise UsageError(f'--wait: got {text!r}, allowed a finite number of seconds >= 0 '
                         '(0 waits for ever)')
    return value


def _run(args) -> int:
    """``wheelflat-sim monitor``: show the node until q, Ctrl-C or SIGTERM."""
    from ..node.monitor import Monitor, MonitorError
    namespace = parse_namespace('--namespace', args.namespace)
    wait_s = _wait_seconds(args.wait)
    with StopSignals() as signals, _Keys() as keys:
        try:
            return Monitor(namespace, PROG).run(wait_s, lambda: signals.received is not None
                                                or keys.quit())
        except MonitorError as exc:
            raise CommandError(str(exc)) from None


class _Keys:
    """``q`` from the terminal, read without waiting for Enter (when stdin is one)."""

    def __init__(self):
        self._saved = None

    def __enter__(self):
        if sys.stdin.isatty():
            import termios
            import tty
            self._saved = termios.tcgetattr(sys.stdin.fileno())
            tty.setcbreak(sys.stdin.fileno())
        return self

    def __exit__(self, *exc):
        if self._saved is not None:
            import termios
            termios.tcsetattr(sys.stdin.fileno(), termios.TCSADRAIN, self._saved)
        return False

    def quit(self) -> bool:
        """Return True once q (or Q) was typed."""
        if self._saved is None:
            return False
        while select.select([sys.stdin], [], [], 0.0)[0]:
            key = os.read(sys.stdin.fileno(), 1)
            if key in (b'q', b'Q') or not key:
                return True
        return False
