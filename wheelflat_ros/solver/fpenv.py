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

"""Subnormal numbers flushed to zero while the step kernel runs (x86-64).

The track's response to the contact decays along the rail; on a long track
it falls below 1e-308 far from the wheel, where the numbers become
subnormal and every operation on them takes the processor some hundred
cycles.  The step kernel therefore sets the flush-to-zero and
denormals-are-zero bits of the SSE control register (MXCSR) on entry and
restores the caller's register on exit: results change only below 1e-308,
and nothing outside the kernel is affected.  On other processors both
calls do nothing.
"""

import platform

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

#: MXCSR bits: flush to zero (15) and denormals are zero (6)
FLUSH_BITS = 0x8040

X86_64 = platform.machine().lower() in ('x86_64', 'amd64')


def _mxcsr(builder, name, slot):
    fnty = ir.FunctionType(ir.VoidType(), [ir.IntType(8).as_pointer()])
    fn = cgutils.get_or_insert_function(builder.module, fnty, name)
    builder.call(fn, [builder.bitcast(slot, ir.IntType(8).as_pointer())])


@intrinsic
def flush_subnormals(typingctx):
    """Set FTZ and DAZ in MXCSR; return the register as it was (0 off x86-64)."""
    def codegen(context, builder, signature, args):
        if not X86_64:
            return ir.Constant(ir.IntType(64), 0)
        slot = cgutils.alloca_once(builder, ir.IntType(32))
        _mxcsr(builder, 'llvm.x86.sse.stmxcsr', slot)
        old = builder.load(slot)
        builder.store(builder.or_(old, ir.Constant(ir.IntType(32), FLUSH_BITS)), slot)
        _mxcsr(builder, 'llvm.x86.sse.ldmxcsr', slot)
        return builder.zext(old, ir.IntType(64))
    return types.int64(), codegen


@intrinsic
def restore_fp_control(typingctx, saved):
    """Put back the MXCSR returned by ``flush_subnormals`` (nothing off x86-64)."""
    def codegen(context, builder, signature, args):
        if X86_64:
            slot = cgutils.alloca_once(builder, ir.IntType(32))
            builder.store(builder.trunc(args[0], ir.IntType(32)), slot)
            _mxcsr(builder, 'llvm.x86.sse.ldmxcsr', slot)
        return context.get_dummy_value()
    return types.none(types.int64), codegen
