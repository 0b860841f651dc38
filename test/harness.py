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

"""What the tests share (not a test module): waiting, child processes, refusals.

- :func:`wait_for` polls a condition until it holds or a timeout passes:
  tests wait for what they need, never for a fixed time.
- :func:`child_env` and :class:`Process` run this tree's package in a child
  process (the node, ``wheelflat-sim record-live``), its output collected
  by threads so that a full pipe never blocks it.
- :func:`refused` checks a command's refusal: exit status 2 and one line.
"""

import os
import subprocess
import threading
import time

import pytest

#: The source tree: children import the package from here.
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: The command-line error prefix of ``wheelflat-sim``.
PREFIX = 'wheelflat-sim: error:'


def wait_for(condition, timeout, what='the condition', interval=0.05, fail=True):
    """Poll ``condition()`` until it returns a true value, and return that value.

    After ``timeout`` seconds, fails the test naming ``what`` it waited for
    (a string, or a function called then, for a message that shows the
    state), or with ``fail=False`` returns the last, false value.
    """
    deadline = time.monotonic() + timeout
    while True:
        result = condition()
        if result:
            return result
        if time.monotonic() >= deadline:
            if not fail:
                return result
            pytest.fail(f'timed out after {timeout:g} s waiting for '
                        f'{what() if callable(what) else what}')
        time.sleep(interval)


def child_env(extra=None):
    """Return the environment of a child that imports this tree's package.

    The tree first on PYTHONPATH, unbuffered output; ``extra`` sets
    variables, or removes those whose value is None.
    """
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join(
        [ROOT] + [p for p in env.get('PYTHONPATH', '').split(os.pathsep) if p])
    env['PYTHONUNBUFFERED'] = '1'
    for name, value in (extra or {}).items():
        if value is None:
            env.pop(name, None)
        else:
            env[name] = value
    return env


class Process:
    """A child process run from ROOT, its stdout and stderr collected by threads."""

    def __init__(self, argv, env=None):
        self.proc = subprocess.Popen(argv, cwd=ROOT, env=child_env(env), stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True)
        self.out, self.err = [], []
        self.took_s = None
        self._threads = [threading.Thread(target=self._read, args=(s, into), daemon=True)
                         for s, into in ((self.proc.stdout, self.out),
                                         (self.proc.stderr, self.err))]
        for thread in self._threads:
            thread.start()

    @staticmethod
    def _read(stream, into):
        for line in stream:
            into.append(line)

    @property
    def stdout(self):
        return ''.join(self.out)

    @property
    def stderr(self):
        return ''.join(self.err)

    def join_readers(self, timeout=5.0):
        """Wait until the reader threads have read the ended process's output."""
        for thread in self._threads:
            thread.join(timeout)

    def wait_for_line(self, text, timeout):
        """Wait until a line of stderr holds ``text``; fail if the process ends first."""
        def said():
            if any(text in line for line in list(self.err)):
                return True
            if self.proc.poll() is not None:
                self.join_readers()
                if not any(text in line for line in list(self.err)):
                    pytest.fail(f'no {text!r} before the exit (status {self.proc.returncode}); '
                                f'stderr:\n{self.stderr}')
                return True
            return False
        wait_for(said, timeout, lambda: f'{text!r}; stderr:\n{self.stderr}')

    def end(self, sig, timeout=30.0):
        """Send ``sig``, wait for the exit; return the exit status.

        ``took_s`` is then the time from the signal to the exit.
        """
        sent = time.monotonic()
        self.proc.send_signal(sig)
        try:
            self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            pytest.fail(f'{self.proc.args[:4]} did not end within {timeout} s:\n{self.stderr}')
        self.took_s = time.monotonic() - sent
        self.join_readers()
        return self.proc.returncode

    def kill(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


def refused(capsys, status, named, prefix=PREFIX):
    """Check a refusal: exit status 2, one line on stderr naming ``named``, nothing on stdout.

    Returns that line.
    """
    assert status == 2
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(prefix) and named in err[0], err
    assert captured.out == ''
    return err[0]


def same_message(a: bytes, b: bytes, msgtype: str = None) -> bool:
    """Tell whether two CDR messages are the same: byte for byte, or, of ``msgtype``, decoded.

    CDR leaves the content of its alignment padding undefined, and rclpy's
    serialiser does not always zero it (a live DiagnosticArray's padding
    after a string held a stray byte): a message of ``msgtype`` of the same
    length whose decoded fields are equal is the same message.
    """
    if a == b:
        return True
    if msgtype is None or len(a) != len(b):
        return False
    from rosbags.typesys import get_typestore, Stores
    store = get_typestore(Stores.ROS2_JAZZY)
    return repr(store.deserialize_cdr(a, msgtype)) == repr(store.deserialize_cdr(b, msgtype))
