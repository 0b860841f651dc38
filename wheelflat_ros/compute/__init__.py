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

"""Where trains are computed: a pool of workers, each computing one job at a time.

A train's passage does not depend on the next one's, so the node computes
the coming trains ahead while it publishes the current one.  ``pool``
holds :func:`~.pool.make_pool` and the three pools: one background thread,
long-lived worker processes (``processes``), or a Dask scheduler; ``jobs``
the API they share (submit a job, collect what is done, take a result);
``scheduler`` the connection to a Dask scheduler by address (the sweep
connects through it too); ``errors`` what goes wrong, in one line.  No ROS
import here.
"""
