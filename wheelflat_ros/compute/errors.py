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

"""What goes wrong in a pool or on its way to a scheduler, in one line."""


def one_line(exc: BaseException) -> str:
    """Return an exception as one line: its type's name, then its text."""
    text = ' '.join(str(exc).split())
    return f'{type(exc).__name__}: {text}' if text else type(exc).__name__


class JobFailed(RuntimeError):
    """A job gave no result: its task raised, its worker kept dying, or the pool closed."""


class EngineError(RuntimeError):
    """Dask cannot start or be reached (a scheduler that does not answer in time)."""
