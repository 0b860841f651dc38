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

"""The ROS 2 node ``track_sim``: a thin adapter over the solver.

``ros_params`` turns the schema into ROS parameters and checks changes,
``publishing`` picks the samples from the solver's records and fills the
standard messages, and ``track_sim`` runs the solver and publisher threads
and holds the entry point.  No physics lives here.
"""
