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

"""The private APIs of wheelflat_ros.compat, each exercised for real.

Each test fails when the library under its entry changes the behaviour the
package relies on.
"""

import collections
import logging
import os
import signal
import subprocess
import sys
import threading
import time

import numba
import numpy as np
import pytest

from wheelflat_ros import compat


# -- numba's _nrt=False --------------------------------------------------------

Arrays = collections.namedtuple('Arrays', 'a b c')


@numba.njit(inline='always')
def _helper(p, i):
    total = 0.0
    for j in range(i):
        if p.a[j] > 2.0:            # an early exit, as the kernel's helpers have
            return total
        total += p.a[j] * p.b[j]
    p.c[i] = total
    return total


def _kernel(p, n):
    total = 0.0
    for i in range(n):
        if i % 2:
            total += _helper(p, i)
    return total


def _reference_counts(options):
    """Compile and run a probe whose inlined helper takes a tuple of arrays; count NRT calls."""
    kernel = numba.njit(**{k: v for k, v in options.items() if k != 'cache'})(_kernel)
    assert kernel(Arrays(np.arange(4.0), np.ones(4), np.zeros(4)), 4) == 3.0
    ir = kernel.inspect_llvm(kernel.signatures[0])
    return ir.count('NRT_incref') + ir.count('NRT_decref')


def test_nrt_false_compiles_without_reference_counts():
    with_runtime = {k: v for k, v in compat.STEP_KERNEL_OPTIONS.items() if k != '_nrt'}
    assert _reference_counts(with_runtime) > 0       # the probe sees counts when they are there
    assert compat.STEP_KERNEL_OPTIONS['_nrt'] is False
    assert _reference_counts(compat.STEP_KERNEL_OPTIONS) == 0


def test_nrt_false_refuses_an_allocation():
    options = {k: v for k, v in compat.STEP_KERNEL_OPTIONS.items() if k != 'cache'}

    def allocating(n):
        return np.zeros(n).sum()

    with pytest.raises(numba.core.errors.TypingError):
        numba.njit(**options)(allocating)(3)
    assert numba.njit(allocating)(3) == 0.0          # with the runtime it compiles


# -- MXCSR ---------------------------------------------------------------------

#: MXCSR's control bits (the six below are status flags), and FTZ | DAZ
CONTROL = 0xffc0
FLUSH = 0x8040


@numba.njit
def _halve_with(control, x):
    saved = compat.get_mxcsr()
    compat.set_mxcsr(control)
    y = x * 0.5
    compat.set_mxcsr(saved)
    return y


@pytest.mark.skipif(not compat.X86_64, reason='MXCSR is an x86-64 register')
def test_mxcsr_round_trip():
    # The low six bits are sticky status flags that any arithmetic may set:
    # the control bits (masks, rounding, FTZ, DAZ) are compared.
    saved = compat.get_mxcsr()
    assert saved & 0x1f80 == 0x1f80                  # the exceptions masked, as at start-up
    assert saved & FLUSH == 0
    try:
        compat.set_mxcsr(saved | FLUSH)              # flush-to-zero, denormals-are-zero
        assert compat.get_mxcsr() & CONTROL == (saved | FLUSH) & CONTROL
    finally:
        compat.set_mxcsr(saved)
    assert compat.get_mxcsr() & CONTROL == saved & CONTROL
    tiny = 1e-310
    assert _halve_with(saved | FLUSH, tiny) == 0.0   # the bits act on the arithmetic
    assert _halve_with(saved, tiny) == tiny / 2
    assert compat.get_mxcsr() & CONTROL == saved & CONTROL


# -- PyThreadState_SetAsyncExc ---------------------------------------------------

class _Ended(BaseException):
    pass


def test_raise_in_thread_ends_a_sleeping_thread():
    seen = []
    started = threading.Event()

    def sleeper():
        started.set()
        try:
            for _ in range(2000):                    # 20 s at most
                time.sleep(0.01)
        except _Ended:
            seen.append('ended')

    thread = threading.Thread(target=sleeper)
    thread.start()
    started.wait(10.0)
    assert compat.raise_in_thread(thread, _Ended)
    thread.join(10.0)
    assert not thread.is_alive()
    assert seen == ['ended']
    assert not compat.raise_in_thread(thread, _Ended)   # gone: nothing to ask


# -- Linux: a child that ends with its parent ----------------------------------

#: A parent that starts a child, prints its pid once the child says it is
#: tied (or not), and sleeps; the child sleeps a minute.
PARENT = r"""
import subprocess, sys, time
child = subprocess.Popen([sys.executable, '-c', CHILD], stdout=subprocess.PIPE, text=True)
print(child.pid, child.stdout.readline().strip(), flush=True)
time.sleep(60)
"""
CHILD = r"""
import os, sys, time
from wheelflat_ros.compat import end_with_parent
print(end_with_parent(int(sys.argv[1]) if len(sys.argv) > 1 else os.getppid()), flush=True)
time.sleep(60)
"""


def _alive(pid):
    """Whether ``pid`` runs (not gone, not a zombie waiting for its reaper)."""
    try:
        with open(f'/proc/{pid}/stat', encoding='utf-8') as stat:
            return stat.read().rsplit(')', 1)[1].split()[0] != 'Z'
    except OSError:
        return False


@pytest.mark.skipif(not sys.platform.startswith('linux') or not os.path.exists('/proc/self'),
                    reason='PR_SET_PDEATHSIG is Linux')
def test_end_with_parent_ends_the_child_of_a_killed_parent():
    from harness import child_env, wait_for
    parent = subprocess.Popen([sys.executable, '-c', f'CHILD = {CHILD!r}\n' + PARENT],
                              env=child_env(), stdout=subprocess.PIPE, text=True)
    pid = None
    try:
        pid, tied = parent.stdout.readline().split()
        pid = int(pid)
        assert tied == 'True' and _alive(pid)
        parent.kill()
        parent.wait(10.0)
        wait_for(lambda: not _alive(pid), 10.0, 'the child to end with its parent')
    finally:
        parent.kill()
        parent.wait()
        if pid is not None and _alive(pid):
            os.kill(pid, signal.SIGKILL)


def test_end_with_parent_ends_at_once_when_the_parent_is_gone_already():
    from harness import child_env
    # a parent pid that is not the child's: as if the parent had ended before the call
    done = subprocess.run([sys.executable, '-c', CHILD, '1'], env=child_env(),
                          capture_output=True, text=True, timeout=60)
    if not sys.platform.startswith('linux'):
        assert done.returncode == 0 and done.stdout.strip() == 'False'
        return
    assert done.returncode == -signal.SIGKILL and done.stdout == '', done


#: A process that starts a forkserver child, which ties itself to its parent
#: (the server) and releases the server's lifeline; prints the child's pid,
#: the server's, what the child's release returned and what its own returned.
FORKSERVER_CLIENT = r"""
import multiprocessing, os, time
from wheelflat_ros import compat


def child(conn):
    compat.end_with_parent(os.getppid())
    conn.send((os.getpid(), os.getppid(), compat.release_forkserver_lifeline()))
    time.sleep(60)


if __name__ == '__main__':
    context = multiprocessing.get_context('forkserver')
    ours, theirs = context.Pipe()
    context.Process(target=child, args=(theirs,), daemon=True).start()
    pid, server, released = ours.recv()
    print(pid, server, released, compat.release_forkserver_lifeline(), flush=True)
    time.sleep(60)
"""


@pytest.mark.skipif(not sys.platform.startswith('linux') or not os.path.exists('/proc/self'),
                    reason='PR_SET_PDEATHSIG is Linux')
def test_a_released_forkserver_child_ends_with_the_starting_process(tmp_path):
    """The server ends with the process that started it, and the child with the server."""
    from harness import child_env, wait_for
    script = tmp_path / 'forkserver_client.py'      # a file: the child imports it by path
    script.write_text(FORKSERVER_CLIENT, encoding='utf-8')
    parent = subprocess.Popen([sys.executable, str(script)], env=child_env(),
                              stdout=subprocess.PIPE, text=True)
    pids = []
    try:
        child, server, released, in_parent = parent.stdout.readline().split()
        pids = [int(child), int(server)]
        assert released == 'True' and in_parent == 'False'
        assert all(_alive(pid) for pid in pids)
        parent.kill()
        parent.wait(10.0)
        wait_for(lambda: not any(_alive(pid) for pid in pids), 10.0,
                 'the forkserver and its child to end with the starting process')
    finally:
        parent.kill()
        parent.wait()
        for pid in pids:
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)


# -- rclpy ---------------------------------------------------------------------

def _rclpy_context():
    rclpy = pytest.importorskip('rclpy')
    context = rclpy.Context()
    rclpy.init(context=context)
    return rclpy, context


def test_take_raw_takes_what_was_published():
    rclpy, context = _rclpy_context()
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from builtin_interfaces.msg import Time
    from rosgraph_msgs.msg import Clock
    from rclpy.serialization import deserialize_message
    try:
        node = Node('compat_take_raw', context=context, start_parameter_services=False)
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        sub = node.create_subscription(Clock, '/compat_take_raw', lambda raw: None, qos,
                                       raw=True)
        pub = node.create_publisher(Clock, '/compat_take_raw', qos)
        deadline = time.monotonic() + 10.0
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.01)
        before = time.time_ns()
        for k in (1, 2):
            pub.publish(Clock(clock=Time(sec=k, nanosec=3)))
        taken = []
        while len(taken) < 2 and time.monotonic() < deadline:
            got = compat.take_raw(sub)
            if got is None:
                time.sleep(0.01)
            else:
                taken.append(got)
        assert [deserialize_message(raw, Clock).clock.sec for raw, _ in taken] == [1, 2]
        assert all(isinstance(raw, bytes) for raw, _ in taken)
        assert all(before <= info['received_timestamp'] <= time.time_ns() for _, info in taken)
        assert compat.take_raw(sub) is None
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def test_the_pre_set_objects_reach_the_on_set_callback():
    rclpy, context = _rclpy_context()
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rcl_interfaces.msg import SetParametersResult

    class Carrier(Parameter):
        def __init__(self, stand_in, note):
            super().__init__(stand_in.name, stand_in.type_, stand_in.value)
            self.note = note

    seen = []

    def pre_set(params):
        return [Carrier(p, f'checked {p.name}') for p in params]

    def on_set(params):
        seen.extend(params)
        return SetParametersResult(successful=True)

    try:
        node = Node('compat_params', context=context, start_parameter_services=False)
        node.declare_parameter('gain', 1.0)
        node.add_pre_set_parameters_callback(pre_set)
        node.add_on_set_parameters_callback(on_set)
        results = node.set_parameters([Parameter('gain', Parameter.Type.DOUBLE, 2.0)])
        assert [r.successful for r in results] == [True]
        assert [type(p) for p in seen] == [Carrier]
        assert seen[0].note == 'checked gain'
        assert node.get_parameter('gain').value == 2.0
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


# -- rosbags' storage ----------------------------------------------------------

def _clock_bytes(store, k):
    clock = store.types['rosgraph_msgs/msg/Clock']
    time_msg = store.types['builtin_interfaces/msg/Time']
    return bytes(store.serialize_cdr(clock(clock=time_msg(sec=k, nanosec=0)),
                                     'rosgraph_msgs/msg/Clock'))


def _on_disk(out):
    """Return the receive times of the messages in the bag's file while it is still open."""
    from wheelflat_ros.bags import unfinished
    return [m[1] for m in unfinished.scan(out).messages]


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_flush_storage_puts_messages_on_disk(tmp_path, storage):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import get_typestore, Stores
    store = get_typestore(Stores.ROS2_JAZZY)
    out = tmp_path / 'bag'
    plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
    writer = Writer(out, version=9, storage_plugin=plugin)
    writer.open()
    connection = writer.add_connection('/clock', 'rosgraph_msgs/msg/Clock', typestore=store)
    for k in range(5):
        writer.write(connection, k, _clock_bytes(store, k))
    assert _on_disk(out) == []              # held in memory or in a transaction
    compat.flush_storage(writer)
    assert _on_disk(out) == [0, 1, 2, 3, 4]
    writer.write(connection, 5, _clock_bytes(store, 5))
    compat.flush_storage(writer)
    assert _on_disk(out) == [0, 1, 2, 3, 4, 5]
    writer.close()
    compat.flush_storage(writer)                     # closed: nothing to do
    with AnyReader([out], default_typestore=store) as reader:
        assert [ns for _, ns, _ in reader.messages()] == [0, 1, 2, 3, 4, 5]


# -- the versions --------------------------------------------------------------

def test_versions_outside_the_tested_ones_are_named():
    assert compat.untested_versions({'numba': '0.68.1', 'rosbags': '0.11.9',
                                     'ros-jazzy-rclpy': '7.1.6'}) == []
    assert compat.untested_versions({'numba': '0.69.0rc1', 'rosbags': '0.12.0'}) == \
        ['numba 0.69.0rc1', 'rosbags 0.12.0']


def test_check_versions_warns_once(monkeypatch, caplog):
    monkeypatch.setattr(compat, '_checked', [])
    monkeypatch.setattr(compat, 'untested_versions', lambda: ['numba 9.0'])
    with caplog.at_level(logging.WARNING, logger='wheelflat_ros.compat'):
        assert compat.check_versions() == ['numba 9.0']
        assert compat.check_versions() == []
    assert [r.getMessage() for r in caplog.records].count(
        'wheelflat_ros: numba 9.0 is untested (tested: 0.68.x); its private APIs are used '
        'in wheelflat_ros/compat.py') == 1


def test_the_installed_versions_are_the_tested_ones():
    assert compat.untested_versions() == []
