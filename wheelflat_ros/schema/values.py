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

"""Values derived from a parameter set that several layers need alike.

The axles and their flats, the contact window, a passage's steps, the
rail's description.
"""

import math
import os
from typing import Any, List, Mapping

from .parameter import WAGON_MODELS


def rail_description(values: Mapping[str, Any]) -> str:
    """Return the rail's irregularities in a few words: 'smooth rail' or 'rail_psd=fra4, ...'.

    Built from the irregularity parameters that are on (the node's start-up
    log and the scenario line of a run's summary say it).
    """
    words = []
    if values['rail_profile_csv']:
        words.append(f"measured profile {os.path.basename(values['rail_profile_csv'])}")
    if values['rail_psd'] != 'none':
        words.append(f"rail_psd={values['rail_psd']} "
                     f"({values['rail_psd_min_wavelength_m']:g}-"
                     f"{values['rail_psd_max_wavelength_m']:g} m, seed "
                     f"{values['rail_psd_seed']})")
    if values['rail_roughness'] != 'none':
        words.append(f"rail_roughness={values['rail_roughness']}")
    if values['weld_dip_depth_mm'] > 0.0:
        words.append(f"weld dip {values['weld_dip_depth_mm']:g} mm at "
                     f"{values['weld_position_m']:g} m")
    if values['corrugation_amplitude_mm'] > 0.0:
        words.append(f"corrugation {values['corrugation_amplitude_mm']:g} mm, "
                     f"{values['corrugation_wavelength_mm']:g} mm wavelength")
    if values['squat_depth_mm'] > 0.0:
        words.append(f"squat {values['squat_depth_mm']:g} mm at "
                     f"{values['squat_position_m']:g} m")
    return ', '.join(words) or 'smooth rail'


def flat_length_m(values: Mapping[str, Any]) -> float:
    """Length of the flat of the chosen shape along the wheel [m]."""
    if values['flat_shape'] == 'rounded':
        return 1e-3 * values['rounded_flat_length_mm']
    return 1e-3 * values['flat_length_mm']


#: The wagon's length over the couplers' pulling faces [m] (the data sheets of
#: schema.consist; here for the section's wagon slots, ``wagon_slots``).
WAGON_LENGTH_M = 13.92
WAGON_AXLES = 4
#: The most wagon slots a train's section may hold (its topics: 4 wheel slots each).
MAX_WAGON_SLOTS = 6


def section_ramps_m(values: Mapping[str, Any]) -> List[float]:
    """Return (entry start, entry end, exit start, exit end) of a train's support ramps [m].

    The entry ramp starts ``section_inset_m`` from the rail's first end and
    is ``section_ramp_m`` long; the exit ramp mirrors it at the other end.
    """
    length = (values['n_sleepers'] - 1) * values['sleeper_spacing_m']
    inset, ramp = values['section_inset_m'], values['section_ramp_m']
    return [inset, inset + ramp, length - inset - ramp, length - inset]


def wagon_slots(values: Mapping[str, Any], length_m: float = WAGON_LENGTH_M,
                axle_spread_m: float = None) -> int:
    """Return the most wagons of ``length_m`` that are near a train's section at once.

    A wagon is near it from its first axle at the entry ramp's start to its
    last axle at the exit ramp's end (solver.train): that span plus its
    axles' spread, wagons one length apart.
    """
    ramps = section_ramps_m(values)
    spread = (values['bogie_centre_distance_m'] + values['bogie_wheelbase_m']
              if axle_spread_m is None else axle_spread_m)
    return int(math.floor((ramps[3] - ramps[0] + spread) / length_m)) + 1


def axle_count(values: Mapping[str, Any]) -> int:
    """Return the wheels of the vehicle model: 1 (quarter), 4 (wagon), a train's wheel slots."""
    model = values['vehicle_model']
    if model == 'train':
        return WAGON_AXLES * wagon_slots(values)
    return WAGON_AXLES if model == 'wagon' else 1


def axle_offsets_m(values: Mapping[str, Any]) -> List[float]:
    """Distance of each axle behind axle 1, the leading one [m] (a train's: of one wagon)."""
    if values['vehicle_model'] not in WAGON_MODELS:
        return [0.0]
    a, b = values['bogie_wheelbase_m'], values['bogie_centre_distance_m']
    return [0.0, a, b, a + b]


#: sound_wheel_point_stride's 0 by vehicle model: the stride it stands for.
AUTOMATIC_POINT_STRIDE = {'quarter': 1, 'wagon': 4, 'train': 4}


def sound_wheel_point_stride(values: Mapping[str, Any]) -> int:
    """Return the window-point stride of the sound wheels (0 resolved by the vehicle model)."""
    return values['sound_wheel_point_stride'] or AUTOMATIC_POINT_STRIDE[values['vehicle_model']]


def axle_flat_lengths_m(values: Mapping[str, Any]) -> List[float]:
    """Length of each wheel's flat, axle 1 first [m] (0: a round wheel)."""
    given = values['axle_flat_lengths_mm']
    if given:
        return [1e-3 * v for v in given]
    return [flat_length_m(values)] + [0.0] * (axle_count(values) - 1)


def axle_flat_angles_deg(values: Mapping[str, Any]) -> List[float]:
    """Return the fixed flat angle of each wheel at the start of a passage [deg]."""
    given = values['axle_flat_angles_deg']
    return list(given) if given else [values['flat_angle_deg']] * axle_count(values)


def contact_window_half_width_m(values: Mapping[str, Any]) -> float:
    """Half-width of the contact window: half the longest flat plus the margin [m]."""
    return 0.5 * max(axle_flat_lengths_m(values)) + 1e-3 * values['contact_margin_mm']


def passage_steps(values: Mapping[str, Any]) -> int:
    """Return the time steps of one passage: start_position_m to end_position_m at speed_kmh."""
    span = values['end_position_m'] - values['start_position_m']
    return int(math.floor(span / (values['speed_kmh'] / 3.6 * values['time_step_s']) + 1e-9))
