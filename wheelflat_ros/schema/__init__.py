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

"""The one parameter schema of wheelflat_ros.

Every parameter is declared here once: name, type, unit, default, allowed
range, meaning, and whether it may change while the node runs.  The shipped
``config/params.yaml``, the offline command's ``--set``, the ROS parameter
descriptors and the table of docs/PARAMETERS.md are all generated from :data:`PARAMETERS`.

Defaults are Table 1 of the paper and its scenario (100 km/h, 100 mm flat,
41 sleepers).  Units are in the names where a name alone would be ambiguous.

The package's parts: ``parameter`` (one parameter and the checks of a
value), ``table`` (:data:`PARAMETERS`, the long one), ``values`` (values
derived from a parameter set), ``checks`` (a whole set: names, the rules
between parameters, what a passage may cost, resolving overrides) and
``files`` (parameter files and the generated YAML and Markdown),
``consist`` (a train file: the vehicles of a train, front to back),
``timetable`` (a timetable: the trains of a day, in order, cycled) and
``yaml_nodes`` (the two file readers' YAML nodes, each error naming its
line).  What they export is this package's interface.
"""

from .parameter import NODE_NAME, Parameter, ParameterError
from .table import (BY_NAME, defaults, GROUPS, PARAMETERS, sensor_parameter_names, SITE_PARAMETERS,
                    TABLE_HINT, VEHICLE_DEFAULTS)
from .values import (AUTOMATIC_POINT_STRIDE, axle_count, axle_flat_angles_deg, axle_flat_lengths_m,
                     axle_offsets_m, contact_window_half_width_m, flat_length_m, passage_steps,
                     MAX_WAGON_SLOTS, rail_description, section_ramps_m,
                     sound_wheel_point_stride, wagon_slots)
from .checks import (changed, check_consistency, LOCAL_DEFECTS, lookup, MAX_PASSAGE_STEPS,
                     parse_assignment, resolve, select, unknown_parameter)
from .consist import Consist, read_consist, Vehicle, VehicleType
from .timetable import (read_timetable, ScheduledTrain, Timetable, TimetableEntry,
                        traffic_of)
from .files import (load_params_file, params_yaml, PROJECT_YAML_HEAD, read_yaml_file,
                    to_markdown_table, to_yaml, USER_YAML_HEAD)

__all__ = [
    'AUTOMATIC_POINT_STRIDE',
    'axle_count',
    'axle_flat_angles_deg',
    'axle_flat_lengths_m',
    'axle_offsets_m',
    'BY_NAME',
    'changed',
    'check_consistency',
    'Consist',
    'contact_window_half_width_m',
    'defaults',
    'flat_length_m',
    'GROUPS',
    'load_params_file',
    'LOCAL_DEFECTS',
    'lookup',
    'MAX_PASSAGE_STEPS',
    'MAX_WAGON_SLOTS',
    'NODE_NAME',
    'Parameter',
    'ParameterError',
    'PARAMETERS',
    'params_yaml',
    'parse_assignment',
    'passage_steps',
    'PROJECT_YAML_HEAD',
    'rail_description',
    'section_ramps_m',
    'read_consist',
    'read_timetable',
    'traffic_of',
    'wagon_slots',
    'read_yaml_file',
    'resolve',
    'ScheduledTrain',
    'select',
    'sensor_parameter_names',
    'SITE_PARAMETERS',
    'sound_wheel_point_stride',
    'TABLE_HINT',
    'Timetable',
    'TimetableEntry',
    'to_markdown_table',
    'to_yaml',
    'unknown_parameter',
    'USER_YAML_HEAD',
    'Vehicle',
    'VEHICLE_DEFAULTS',
    'VehicleType',
]
