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

"""A Dask scheduler by address, with a short timeout.

``dask scheduler``, dask-jobqueue or dask-kubernetes run it; the sweep's
engine and the pool's :class:`~.pool.DaskPool` connect through
:func:`connect`, so that an unreachable scheduler is one error after a few
seconds and not a hang.
"""

from .errors import EngineError, one_line

#: Seconds to wait for a scheduler given by address.
CONNECT_TIMEOUT_S = 5.0


def connect(address: str, timeout_s: float = CONNECT_TIMEOUT_S):
    """Return a ``distributed.Client`` of the scheduler at ``address``.

    Raises :class:`EngineError` with the reason on one line when the
    scheduler does not answer within ``timeout_s``.
    """
    from distributed import Client
    try:
        return Client(address, timeout=timeout_s)
    except Exception as exc:              # refused, timed out, a bad address
        raise EngineError(one_line(exc)) from None
