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

"""Every use of an undocumented or private API of a library, in one place.

Each entry names the versions it was tested on and the test of
test/test_compat.py that fails if the library changes under it;
:func:`check_versions` warns once when an installed library is outside the
tested versions (``TESTED``).  This module imports nothing from the package
and no library at import time but numba's code-generation layer (the MXCSR
intrinsics need it), so that any layer may use it.

The entries:

- ``STEP_KERNEL_OPTIONS``: numba's private ``_nrt=False`` jit option.
- ``get_mxcsr`` / ``set_mxcsr``: LLVM's x86 SSE intrinsics through numba's
  ``intrinsic`` extension and llvmlite's IR builder.
- ``raise_in_thread``: CPython's ``PyThreadState_SetAsyncExc`` by ctypes.
- ``take_raw``: rclpy's ``Subscription.handle.take_message``.
- ``PARAMETER_OBJECT_FLOW``: rclpy hands the objects the pre-set callback
  returns to the on-set callbacks as they are.
- ``flush_storage``: rosbags' writer storage internals.
- ``end_with_parent``: Linux's ``prctl(PR_SET_PDEATHSIG)`` by ctypes.
- ``release_forkserver_lifeline``: multiprocessing's forkserver's private
  ``_forkserver_alive_fd``.
"""

import ctypes
import logging
import os
import platform
import signal
import sys
import threading

from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

#: Tested versions per distribution: (first tested, first not tested).
TESTED = {
    'numba': ((0, 68), (0, 69)),
    'ros-jazzy-rclpy': ((7, 1), (7, 2)),
    'rosbags': ((0, 11), (0, 12)),
}

_log = logging.getLogger(__name__)
_checked = []

# -- numba: the step kernel without its runtime --------------------------------

#: The step kernel's compile options (solver.step.advance).
#:
#: ``_nrt=False`` (undocumented; numba 0.68.1 with llvmlite 0.50.0) compiles
#: the kernel without numba's runtime: with it, every array handed to an
#: inlined helper (each one of a tuple argument) costs an atomic increment
#: and decrement of its reference count, 11 to 16 % of the step.  The kernel
#: allocates nothing, so it needs no runtime; without one, an allocation is
#: a typing error at compile time, not a leak.  Helpers it calls without
#: inlining keep the runtime, and their reference counts on its arrays
#: (which carry no runtime record) are no-ops.
#: test_compat.py::test_nrt_false_compiles_without_reference_counts (and
#: test_code_health.py on the kernel itself) fails if numba ignores it.
STEP_KERNEL_OPTIONS = dict(cache=True, nogil=True, fastmath={'contract'}, _nrt=False)

# -- the x86-64 SSE control register -------------------------------------------

#: True on x86-64, where ``get_mxcsr`` / ``set_mxcsr`` reach the register
X86_64 = platform.machine().lower() in ('x86_64', 'amd64')


def _mxcsr_call(builder, name, slot):
    fnty = ir.FunctionType(ir.VoidType(), [ir.IntType(8).as_pointer()])
    fn = cgutils.get_or_insert_function(builder.module, fnty, name)
    builder.call(fn, [builder.bitcast(slot, ir.IntType(8).as_pointer())])


@intrinsic
def _stmxcsr(typingctx):
    def codegen(context, builder, signature, args):
        if not X86_64:
            return ir.Constant(ir.IntType(64), 0)
        slot = cgutils.alloca_once(builder, ir.IntType(32))
        _mxcsr_call(builder, 'llvm.x86.sse.stmxcsr', slot)
        return builder.zext(builder.load(slot), ir.IntType(64))
    return types.int64(), codegen


@intrinsic
def _ldmxcsr(typingctx, value):
    def codegen(context, builder, signature, args):
        if X86_64:
            slot = cgutils.alloca_once(builder, ir.IntType(32))
            builder.store(builder.trunc(args[0], ir.IntType(32)), slot)
            _mxcsr_call(builder, 'llvm.x86.sse.ldmxcsr', slot)
        return context.get_dummy_value()
    return types.none(types.int64), codegen


@njit(cache=True, nogil=True, inline='always')
def get_mxcsr():
    """Return this thread's MXCSR (0 off x86-64); from Python or numba code.

    LLVM's ``llvm.x86.sse.stmxcsr`` through numba's ``intrinsic`` and
    llvmlite's IR builder (numba 0.68.1, llvmlite 0.50.0; numba documents
    ``intrinsic``, not the ``cgutils`` helpers used here).
    test_compat.py::test_mxcsr_round_trip fails if they change.
    """
    return _stmxcsr()


@njit(cache=True, nogil=True, inline='always')
def set_mxcsr(value):
    """Load ``value`` into this thread's MXCSR (nothing off x86-64); see ``get_mxcsr``."""
    _ldmxcsr(value)


# -- CPython: an exception raised in another thread ------------------------------

def raise_in_thread(thread: threading.Thread, exc_type: type) -> bool:
    """Make ``thread`` raise ``exc_type`` at its next Python instruction; True if asked.

    CPython's ``PyThreadState_SetAsyncExc`` (in the C API, not in Python's;
    tested on CPython 3.12.1): the exception is raised when the thread next
    runs Python code, so a native call it is in (scipy, llvmlite) first
    returns normally.  Nothing else in rclpy or the standard library stops a
    thread that does not poll a flag.
    test_compat.py::test_raise_in_thread_ends_a_sleeping_thread fails if
    CPython changes it.
    """
    set_async_exc = ctypes.PYFUNCTYPE(ctypes.c_int, ctypes.c_ulong, ctypes.py_object)(
        ('PyThreadState_SetAsyncExc', ctypes.pythonapi))
    return thread.ident is not None and set_async_exc(thread.ident, exc_type) == 1


# -- rclpy ---------------------------------------------------------------------

def take_raw(subscription):
    """Return the next message queued on the raw ``subscription``: (CDR bytes, info), or None.

    rclpy has no public call that takes a queued message without an
    executor wake-up per message, so this calls what the executor calls
    (``Subscription.handle.take_message(msg_type, raw)``; rclpy 7.1.6 of
    Jazzy), under the handle's context manager as the executor does.
    ``info`` is rmw's message info (``received_timestamp``,
    ``source_timestamp``, in ns).
    test_compat.py::test_take_raw_takes_what_was_published fails if rclpy
    changes under it.
    """
    handle = subscription.handle
    with handle:
        return handle.take_message(subscription.msg_type, True)


#: rclpy's parameter callbacks (rclpy 7.1.6 of Jazzy): the list the pre-set
#: callback (``Node.add_pre_set_parameters_callback``) returns reaches the
#: on-set callbacks as the same objects, after rclpy's descriptor checks.
#: rclpy documents the order, not that the objects are kept: a subclass of
#: ``rclpy.parameter.Parameter`` that the pre-set callback returns arrives
#: as that subclass.  node/ros_params.py's ``Refusal`` rides on it (a
#: refused change carries the schema's reason to the on-set callback).
#: test_compat.py::test_the_pre_set_objects_reach_the_on_set_callback fails
#: if rclpy copies or converts them.
PARAMETER_OBJECT_FLOW = 'rclpy.node.Node._set_parameters: pre-set result -> on-set callbacks'

# -- rosbags -------------------------------------------------------------------


def flush_storage(writer) -> None:
    """Put the messages of rosbags' ``writer`` written so far on disk.

    rosbags 0.11.9 has no public flush: its MCAP storage keeps the messages
    of an open chunk (up to 1 MiB) in memory, and its sqlite3 storage
    commits only on close.  This closes the open MCAP chunk (rosbags' own
    ``close_chunk``, which also keeps the chunk's index for the summary)
    and flushes the file, or commits the sqlite3 transaction (the private
    ``writer.storage`` and its ``conn``, ``chunk``, ``bio``).
    test_compat.py::test_flush_storage_puts_messages_on_disk fails if
    rosbags changes under it.
    """
    storage = writer.storage
    if storage is None:
        return
    if hasattr(storage, 'conn'):                  # sqlite3
        storage.conn.commit()
        return
    if storage.chunk.bio.tell():                  # MCAP: an open chunk with messages
        storage.close_chunk()
    storage.bio.flush()


# -- Linux: a child process that ends with its parent ---------------------------

#: prctl's option that names the signal a process gets when its parent ends
PR_SET_PDEATHSIG = 1


def end_with_parent(parent_pid: int, sig: int = signal.SIGKILL) -> bool:
    """Have the kernel send this process ``sig`` when its parent ends; True where it can.

    Linux's ``prctl(PR_SET_PDEATHSIG, sig)`` through glibc by ctypes (the
    standard library has no call for it; tested on Linux 6.18 with glibc
    2.36): the signal comes when the *thread* that started this process
    ends, so the parent must wait for the child in the thread that started
    it.  A parent that ended before the call (this process's parent is no
    longer ``parent_pid``) ends this process at once.  Elsewhere than Linux,
    does nothing and returns False.
    test_compat.py::test_end_with_parent_ends_the_child_of_a_killed_parent
    fails if it stops working.
    """
    if not sys.platform.startswith('linux'):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(PR_SET_PDEATHSIG, ctypes.c_ulong(int(sig)), ctypes.c_ulong(0),
                      ctypes.c_ulong(0), ctypes.c_ulong(0)) != 0:
            return False
    except (OSError, AttributeError):     # no libc prctl
        return False
    if os.getppid() != parent_pid:        # the parent ended before the call
        os.kill(os.getpid(), sig)
    return True


# -- multiprocessing: a forkserver child that does not keep the server alive ---

def release_forkserver_lifeline() -> bool:
    """Close this forkserver child's copy of the server's lifeline; True if it held one.

    multiprocessing's forkserver (CPython 3.12.1) ends when the write end
    of its "alive" pipe is closed everywhere, and each process it forks
    inherits a copy (the private ``_forkserver._forkserver_alive_fd`` of
    ``multiprocessing.forkserver``, kept for starting processes of its own):
    a busy child then keeps the server alive after the process that started
    the server has ended, and ``end_with_parent`` in the child (its parent
    is the server) never fires.  Closing the copy ties the server's life to
    the starting process alone.  Does nothing (False) in a process that
    started a server itself or holds no copy.
    test_compat.py::test_a_released_forkserver_child_ends_with_the_starting_process
    fails if CPython changes it.
    """
    from multiprocessing import forkserver
    server = getattr(forkserver, '_forkserver', None)
    fd = getattr(server, '_forkserver_alive_fd', None)
    if not isinstance(fd, int) or getattr(server, '_forkserver_pid', None) is not None:
        return False
    server._forkserver_alive_fd = None
    try:
        os.close(fd)
    except OSError:                       # closed already
        return False
    return True


# -- the versions --------------------------------------------------------------

def _version_tuple(text):
    parts = []
    for piece in text.split('.'):
        digits = ''.join(c for c in piece if c.isdigit())
        if not digits:
            break
        parts.append(int(digits))
        if digits != piece:
            break
    return tuple(parts)


def untested_versions(installed=None):
    """Return 'name version' of each installed library outside ``TESTED``.

    ``installed`` maps a distribution's name to its version (default: what
    importlib.metadata finds; a library not installed is not listed).
    """
    if installed is None:
        from importlib import metadata
        installed = {}
        for name in TESTED:
            try:
                installed[name] = metadata.version(name)
            except metadata.PackageNotFoundError:
                pass
    found = []
    for name, version in installed.items():
        low, high = TESTED[name]
        if not low <= _version_tuple(version) < high:
            found.append(f'{name} {version}')
    return found


def check_versions() -> list:
    """Warn once per process (logging) when a library is outside the tested versions.

    Returns the libraries outside them (empty after the first call).
    """
    if _checked:
        return []
    _checked.append(True)
    found = untested_versions()
    for entry in found:
        tested = '.'.join(map(str, TESTED[entry.split()[0]][0]))
        _log.warning('wheelflat_ros: %s is untested (tested: %s.x); its private APIs are '
                     'used in wheelflat_ros/compat.py', entry, tested)
    return found
