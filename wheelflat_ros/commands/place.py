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

"""Where a recording writes its bag, and the signals that end it early.

A bag is written straight into its directory, as ``ros2 bag record`` does:
the storage file grows as the recording goes (flushed chunk by chunk, so a
killed recorder leaves what it had flushed), and metadata.yaml appears only
when the bag is closed.  A bag without metadata.yaml is therefore visibly
unfinished, for rosbag2 and for :mod:`wheelflat_ros.bags.reader` alike.

:class:`BagPlace` prepares the directory (an existing bag is kept aside
under ``--force`` and put back if the new recording fails) and removes a
failed recording.  :class:`StopSignals` turns SIGINT and SIGTERM into a
flag that the recording loop reads between chunks, so a signal never cuts
a message or the bag's index in half; ``sweep`` and ``monitor`` end on it
too.  Elsewhere (``run``, ``plot``), :func:`sigterm_interrupts` makes
SIGTERM raise :class:`Terminated`, a KeyboardInterrupt, so that it cleans
up as Ctrl-C does.  Signals are the commands' business: no layer below this one
installs a handler.
"""

import contextlib
import fnmatch
import os
import shutil
import signal
import tempfile
import threading
from typing import Optional

from .common import UsageError

SIGNAL_STATUS = {signal.SIGINT: 130, signal.SIGTERM: 143}


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where SIGINT raises KeyboardInterrupt (:func:`sigterm_interrupts`)."""


@contextlib.contextmanager
def sigterm_interrupts():
    """While active, SIGTERM raises :class:`Terminated` in the main thread.

    So a command's clean-up (``write_staged``'s temporary directory, say)
    runs for SIGTERM as for SIGINT.  Outside the main thread (where no
    handler can be set) it does nothing.  The previous handler comes back
    on exit.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handle(signum, frame):
        raise Terminated()

    previous = signal.signal(signal.SIGTERM, handle)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def interrupted_by(exc: KeyboardInterrupt) -> signal.Signals:
    """Return the signal that raised ``exc``: SIGTERM for Terminated, else SIGINT."""
    return signal.SIGTERM if isinstance(exc, Terminated) else signal.SIGINT


class BagPlace:
    """The directory ``out`` (absolute, already checked writable) that a bag goes into.

    ``force`` allows a non-empty ``out`` that holds a bag
    (:func:`check_replaceable`): it is moved to a hidden sibling
    ``.NAME.old-*`` when the recording starts, deleted by :meth:`keep`,
    and put back by :meth:`discard`.  ``given`` is the path as the user
    wrote it, for messages.
    """

    def __init__(self, out: str, given: str, force: bool):
        self.out = out
        self.given = given
        self._aside: Optional[str] = None
        if os.path.isdir(out) and os.listdir(out):
            if not force:
                raise UsageError(f'--out {given!r}: exists and is not empty; give --force to '
                                 'replace it, or a new directory')
            check_replaceable(out, given)
        self._force = force

    def prepare(self) -> None:
        """Make room for the bag: ``out`` must not exist when rosbags opens it."""
        parent = os.path.dirname(self.out)
        os.makedirs(parent, exist_ok=True)
        if os.path.isdir(self.out) and not os.path.islink(self.out):
            if os.listdir(self.out):
                self._aside = tempfile.mkdtemp(prefix=f'.{os.path.basename(self.out)}.old-',
                                               dir=parent)
                os.rename(self.out, os.path.join(self._aside, 'bag'))
            else:
                os.rmdir(self.out)

    def keep(self) -> None:
        """Drop the bag this one replaced (the recording is written)."""
        if self._aside is not None:
            shutil.rmtree(self._aside, ignore_errors=True)
            self._aside = None

    def discard(self) -> None:
        """Remove what a failed recording wrote and put back what was there."""
        if os.path.lexists(self.out):
            shutil.rmtree(self.out, ignore_errors=True)
        if self._aside is not None:
            os.rename(os.path.join(self._aside, 'bag'), self.out)
            shutil.rmtree(self._aside, ignore_errors=True)
            self._aside = None


#: What makes a directory a bag that ``--force`` may replace: one of these in it.
BAG_FILES = ('metadata.yaml', '*.mcap', '*.db3')


def _holds_a_bag(folder: str) -> bool:
    names = os.listdir(folder)
    return any(fnmatch.fnmatchcase(name, pattern) for name in names for pattern in BAG_FILES)


def _guarded() -> list:
    """Return the real paths ``--force`` never replaces: the filesystem's root and $HOME."""
    guarded = [os.path.realpath(os.sep)]
    home = os.environ.get('HOME')
    if home:
        guarded.append(os.path.realpath(home))
    return guarded


def check_replaceable(out: str, given: str) -> None:
    """Raise UsageError unless ``--force`` may replace the non-empty directory ``out``.

    It may replace a bag (metadata.yaml, or an MCAP or sqlite3 file, in it:
    a finished or an unfinished recording), and never the working
    directory, a directory that holds it, the root or $HOME.
    """
    real = os.path.realpath(out)
    here = os.path.realpath(os.getcwd())
    where = f'--out {given!r}'
    if real in _guarded():
        raise UsageError(f'{where}: --force never replaces {real!r}; give a bag directory')
    if here == real or here.startswith(real.rstrip(os.sep) + os.sep):
        raise UsageError(f'{where}: --force never replaces the working directory or one that '
                         'holds it; give a bag directory')
    if not _holds_a_bag(real):
        raise UsageError(f'{where}: --force replaces a bag only, and this directory holds no '
                         f'metadata.yaml, .mcap or .db3 file; give a bag directory or a new one')


class StopSignals:
    """While active, SIGINT and SIGTERM set :attr:`received` instead of ending the process.

    With ``interrupt`` the first of them also raises KeyboardInterrupt in the
    main thread (for a loop that blocks in a wait, as Dask's does); later
    ones are only recorded, so the clean-up runs to its end.  The handlers
    are installed explicitly because a process started with SIGINT ignored
    (a background job of a script, a pytest-xdist worker's child) has no
    KeyboardInterrupt otherwise.  Use as a context manager; the previous
    handlers come back on exit.
    """

    def __init__(self, interrupt: bool = False):
        self.received: Optional[int] = None
        self._interrupt = interrupt
        self._previous = {}

    def _handle(self, signum, frame) -> None:
        if self.received is None:
            self.received = signum
            if self._interrupt:
                raise KeyboardInterrupt

    @property
    def status(self) -> int:
        """Return the exit status for the signal received (128 + its number)."""
        return SIGNAL_STATUS.get(self.received, 128 + int(self.received or 0))

    @property
    def name(self) -> str:
        """Return what the received signal is called (SIGINT, SIGTERM), or '' if none came."""
        return signal.Signals(self.received).name if self.received else ''

    def __enter__(self):
        for signum in SIGNAL_STATUS:
            self._previous[signum] = signal.signal(signum, self._handle)
        return self

    def __exit__(self, *exc):
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        return False
