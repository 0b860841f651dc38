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

"""Compile the solver's kernels into numba's on-disk cache.

``python -m wheelflat_ros.solver.precompile`` builds the default model and
takes a few steps, which compiles every kernel the node and the offline
command use (2–4 minutes once; ``make`` does it when it sets up .venv), so
that their first start takes about a second.  It then marks the cache
filled (``kernel_cache.mark_compiled``): the node, finding no such mark,
runs this module as a child process rather than compiling in its own.
"""

import time

from .. import kernel_cache
from ..schema import resolve
from .simulation import Simulation


def main() -> None:
    """Compile (or load) the kernels, mark the cache filled, say how long it took."""
    t0 = time.perf_counter()
    Simulation(resolve({})).start_passage().advance(5)
    kernel_cache.mark_compiled()
    print(f'wheelflat_ros: solver kernels ready in {time.perf_counter() - t0:.1f} s')


if __name__ == '__main__':
    main()
