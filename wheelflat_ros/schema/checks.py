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

"""Checks of a whole parameter set, and resolving overrides onto the defaults.

Names (with the nearest for a misspelt one), the rules between parameters,
what a passage may cost.
"""

import difflib
import math
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple


from .parameter import Parameter, ParameterError
from .table import BY_NAME, defaults, GROUPS, PARAMETERS, TABLE_HINT, VEHICLE_DEFAULTS
from .values import (axle_count, axle_flat_lengths_m, axle_offsets_m, contact_window_half_width_m,
                     flat_length_m, MAX_WAGON_SLOTS, passage_steps, section_ramps_m,
                     wagon_slots)


#: The most time steps a passage may take, checked from the parameters before it
#: starts (:func:`passage_steps`; docs/PARAMETERS.md, "What a passage may cost").
MAX_PASSAGE_STEPS = 20_000_000


def unknown_parameter(name: Any) -> str:
    """Return "unknown parameter 'x' (did you mean y?)": the message for a name not in the schema.

    The suggestion is the schema's nearest name (difflib), if one is near
    enough; the offline command, the params files and the node all refuse
    an unknown name with this text.
    """
    near = difflib.get_close_matches(str(name), list(BY_NAME), n=1)
    hint = f' (did you mean {near[0]}?)' if near else ''
    return f'unknown parameter {name!r}{hint}'


def lookup(name: str) -> Parameter:
    """Return the schema entry ``name`` or raise a ParameterError."""
    try:
        return BY_NAME[name]
    except KeyError:
        raise ParameterError(f'{unknown_parameter(name)}; {TABLE_HINT}') from None


def select(names: Sequence[str] = (), group: Optional[str] = None) -> List[Parameter]:
    """Return the schema entries named (all if none), of ``group`` only if given, in table order.

    Raises a ParameterError for an unknown name (with the nearest one) or
    group (naming the groups).
    """
    for name in names:
        lookup(name)
    if group is not None and group not in GROUPS:
        raise ParameterError(f'--group {group!r}: not a group, allowed one of '
                             f"{', '.join(GROUPS)}")
    return [p for p in PARAMETERS if (not names or p.name in names)
            and (group is None or p.group == group)]


def _check_train(values: Mapping[str, Any]) -> None:
    """Check a train's files and its section (vehicle_model train)."""
    files = [n for n in ('train_file', 'timetable_file') if values[n]]
    if values['vehicle_model'] != 'train':
        if files:
            raise ParameterError(f'parameter {files[0]!r}: is read under vehicle_model train '
                                 f"only, not {values['vehicle_model']}")
        return
    if len(files) != 1:
        raise ParameterError("parameter 'vehicle_model': train needs one of train_file or "
                             f"timetable_file, {'both' if files else 'neither'} given")
    for name in ('axle_flat_lengths_mm', 'axle_flat_angles_deg'):
        if values[name]:
            raise ParameterError(f'parameter {name!r}: allowed none under vehicle_model '
                                 "train (a train's flats and angles are in its train file)")
    ramps = section_ramps_m(values)
    spacing = values['sleeper_spacing_m']
    if ramps[1] >= ramps[2]:
        raise ParameterError(
            f"parameter 'section_inset_m': got {values['section_inset_m']:g}, with "
            f"section_ramp_m {values['section_ramp_m']:g} the two ramps overlap on the "
            f"{(values['n_sleepers'] - 1) * spacing:g} m track")
    if wagon_slots(values) > MAX_WAGON_SLOTS:
        raise ParameterError(
            f"parameter 'n_sleepers': got {values['n_sleepers']}, a train's section holds "
            f'{wagon_slots(values)} wagons at once, allowed at most {MAX_WAGON_SLOTS} '
            f'(its topics: four wheel slots a wagon)')
    margin = contact_window_half_width_m(values) + spacing
    first = int(math.ceil((ramps[1] + margin) / spacing - 1e-9)) + 1
    last = int(math.floor((ramps[2] - margin) / spacing + 1e-9)) + 1
    for name in ('voided_sleepers', 'instrumented_sleepers'):
        outside = [j for j in values[name] if not first <= j <= last]
        if outside:
            raise ParameterError(
                f'parameter {name!r}: sleeper {outside[0]} lies on or next to a ramp of '
                f"the train's section, allowed {first}..{last} (docs/MODEL.md)")


def _check_axles(values: Mapping[str, Any]) -> None:
    """Check the per-axle lists and the wagon's geometry against the vehicle model."""
    if values['vehicle_model'] == 'train':
        return                      # _check_train: the lists are the train file's
    n = axle_count(values)
    for name in ('axle_flat_lengths_mm', 'axle_flat_angles_deg'):
        if values[name] and len(values[name]) != n:
            raise ParameterError(
                f'parameter {name!r}: got {len(values[name])} entries, allowed {n} '
                f"(one per axle of vehicle_model {values['vehicle_model']}) or none")
    if n > 1:
        window = 2e3 * contact_window_half_width_m(values)
        if 1e3 * values['bogie_wheelbase_m'] <= window + 2e3 * values['sleeper_spacing_m'] \
                / values['elements_per_bay']:
            raise ParameterError(
                f"parameter 'bogie_wheelbase_m': got {values['bogie_wheelbase_m']:g}, the "
                f'contact windows ({window:g} mm wide) of two axles must not overlap')
        if values['bogie_centre_distance_m'] <= values['bogie_wheelbase_m']:
            raise ParameterError(
                f"parameter 'bogie_centre_distance_m': got "
                f"{values['bogie_centre_distance_m']:g}, must exceed bogie_wheelbase_m "
                f"({values['bogie_wheelbase_m']:g} m): the bogies would overlap")


#: Defects placed at one point of the track: (depth, length, position) names.
LOCAL_DEFECTS = (('weld_dip_depth_mm', 'weld_dip_length_mm', 'weld_position_m'),
                 ('squat_depth_mm', 'squat_length_mm', 'squat_position_m'))


def _check_irregularities(values: Mapping[str, Any], track_length: float) -> None:
    """Check the combinations of the irregularity and wheel-shape parameters."""
    if values['rail_psd_min_wavelength_m'] >= values['rail_psd_max_wavelength_m']:
        raise ParameterError(
            f"parameter 'rail_psd_min_wavelength_m': got "
            f"{values['rail_psd_min_wavelength_m']:g}, must be below "
            f"rail_psd_max_wavelength_m ({values['rail_psd_max_wavelength_m']:g} m)")
    for depth, _, position in LOCAL_DEFECTS:
        if values[depth] > 0.0 and not 0.0 <= values[position] <= track_length:
            raise ParameterError(
                f'parameter {position!r}: got {values[position]:g}, allowed '
                f'[0, {track_length:g}] m (the track)')
    if values['corrugation_amplitude_mm'] > 0.0:
        span = min(values['corrugation_end_m'], track_length) - values['corrugation_start_m']
        if span < 1e-3 * values['corrugation_wavelength_mm']:
            raise ParameterError(
                f"parameter 'corrugation_end_m': got {values['corrugation_end_m']:g}, the "
                'corrugation must span at least one wavelength of the track from '
                f"corrugation_start_m ({values['corrugation_start_m']:g} m)")
    if values['wheel_polygon_amplitude_mm'] > 0.0 and values['wheel_polygon_order'] == 0:
        raise ParameterError(
            "parameter 'wheel_polygon_order': got 0 with wheel_polygon_amplitude_mm "
            f"{values['wheel_polygon_amplitude_mm']:g}, allowed 1..60 for a polygonal "
            'wheel (or set the amplitude to 0)')
    if values['flat_shape'] == 'rounded':
        flats = [v for v in values['axle_flat_lengths_mm'] if v > 0.0]
        length = min(flats) if flats else values['rounded_flat_length_mm']
        source = 'axle_flat_lengths_mm' if flats else 'rounded_flat_length_mm'
        if values['rounded_flat_depth_mm'] >= 0.25 * length:
            raise ParameterError(
                f"parameter 'rounded_flat_depth_mm': got {values['rounded_flat_depth_mm']:g}, "
                f'must be below a quarter of {source} ({0.25 * length:g} mm)')


def _check_passage_steps(values: Mapping[str, Any]) -> None:
    """Refuse a passage of more than MAX_PASSAGE_STEPS time steps, naming what drives it."""
    steps = passage_steps(values)
    if steps <= MAX_PASSAGE_STEPS:
        return
    span = values['end_position_m'] - values['start_position_m']
    dt = values['time_step_s']
    least = 3.6 * span / (MAX_PASSAGE_STEPS * dt)
    unit = 10.0 ** (math.floor(math.log10(least)) - 2)
    least = math.ceil(least / unit * (1 - 1e-12)) * unit     # 3 digits, rounded up: allowed
    raise ParameterError(
        f"parameter 'speed_kmh': got {values['speed_kmh']:g}, a passage would take "
        f'{steps:,} time steps (time_step_s {dt:g} s over the {span:g} m from '
        f'start_position_m to end_position_m), more than the limit of '
        f'{MAX_PASSAGE_STEPS:,} (MAX_PASSAGE_STEPS); allowed at least {least:.3g} km/h at '
        'that time step and span')


def check_consistency(values: Mapping[str, Any]) -> None:
    """Check the combinations of parameters that single ranges cannot express."""
    radius = values['wheel_radius_m']
    given = values['axle_flat_lengths_mm']
    length_m = max(axle_flat_lengths_m(values)) if given else flat_length_m(values)
    if length_m >= 2.0 * radius * math.sin(math.radians(30.0)):
        name = ('axle_flat_lengths_mm' if given else 'rounded_flat_length_mm'
                if values['flat_shape'] == 'rounded' else 'flat_length_mm')
        shown = 1e3 * length_m
        raise ParameterError(
            f'parameter {name!r}: got {shown:g}, a flat '
            f'on a wheel of radius {radius:g} m must be shorter than '
            f'{2e3 * radius * math.sin(math.radians(30.0)):g} mm '
            '(a chord of at most 60 degrees)')
    half_window_mm = 1e3 * contact_window_half_width_m(values)
    spacing_mm = 2.0 * half_window_mm / (values['contact_points'] - 1)
    if values['contact_model'] == 'distributed' and spacing_mm > 0.5:
        need = int(math.ceil(2.0 * half_window_mm / 0.5)) + 1
        raise ParameterError(
            f"parameter 'contact_points': got {values['contact_points']}, the "
            f'{2 * half_window_mm:g} mm contact window needs at least {need} points '
            '(spacing at most 0.5 mm)')
    track_length = (values['n_sleepers'] - 1) * values['sleeper_spacing_m']
    _check_axles(values)
    span = max(axle_offsets_m(values))
    lo = half_window_mm * 1e-3 + span
    hi = track_length - half_window_mm * 1e-3
    behind = (f' and {span:g} m behind it for the last axle' if span else '')
    for name in ('start_position_m', 'end_position_m'):
        if not lo <= values[name] <= hi:
            raise ParameterError(
                f'parameter {name!r}: got {values[name]:g}, allowed [{lo:g}, {hi:g}] m '
                f'(the contact window must stay on the {track_length:g} m track{behind})')
    step_m = values['speed_kmh'] / 3.6 * values['time_step_s']
    if values['end_position_m'] < values['start_position_m'] + step_m:
        raise ParameterError(
            f"parameter 'end_position_m': got {values['end_position_m']:g}, must be at "
            f"least start_position_m + one time step of travel "
            f"({values['start_position_m'] + step_m:g} m)")
    _check_passage_steps(values)
    for name in ('voided_sleepers', 'instrumented_sleepers'):
        bad = [i for i in values[name] if i > values['n_sleepers']]
        if bad:
            raise ParameterError(
                f'parameter {name!r}: sleeper {bad[0]} does not exist, allowed '
                f"1..{values['n_sleepers']}")
    bad = [k for k in values['shear_bridge_cribs'] if k > values['n_sleepers'] - 1]
    if bad:
        raise ParameterError(
            f"parameter 'shear_bridge_cribs': crib {bad[0]} does not exist, allowed "
            f"1..{values['n_sleepers'] - 1} (crib k lies between sleepers k and k+1)")
    bad = [x for x in values['rail_accelerometer_positions_m'] if x > track_length]
    if bad:
        raise ParameterError(
            f"parameter 'rail_accelerometer_positions_m': got {bad[0]:g}, allowed "
            f'[0, {track_length:g}] m (the track)')
    _check_irregularities(values, track_length)
    _check_train(values)
    if values['report_error_kn'] < values['report_warn_kn']:
        raise ParameterError(
            f"parameter 'report_error_kn': got {values['report_error_kn']:g}, must be at "
            f"least report_warn_kn ({values['report_warn_kn']:g} kN)")
    rate_max = 1.0 / values['time_step_s']
    if values['sample_rate_hz'] > rate_max * (1 + 1e-12):
        raise ParameterError(
            f"parameter 'sample_rate_hz': got {values['sample_rate_hz']:g}, allowed "
            f'at most 1/time_step_s = {rate_max:g} Hz')


def resolve(overrides: Mapping[str, Any], base: Optional[Mapping[str, Any]] = None
            ) -> Dict[str, Any]:
    """Validate ``overrides`` on top of ``base`` (the defaults if None).

    Returns the complete, validated and consistent parameter set; raises
    ParameterError naming the first bad input.  A parameter whose default
    depends on vehicle_model (:data:`VEHICLE_DEFAULTS`) takes the chosen
    model's default unless it is set to another value than the quarter
    model's default (so a complete params file of the quarter's defaults
    works for the wagon); from a ``base``, the untouched ones follow a change
    of the vehicle model.
    """
    vehicle = BY_NAME['vehicle_model']
    if base is None:
        model = vehicle.validate(overrides.get('vehicle_model', vehicle.default))
        values = defaults(model)
    else:
        values = dict(base)
        model = vehicle.validate(overrides.get('vehicle_model', values['vehicle_model']))
        before = values['vehicle_model']
        for name in VEHICLE_DEFAULTS:      # untouched defaults follow the vehicle
            if name not in overrides and values[name] == BY_NAME[name].default_for(before):
                values[name] = BY_NAME[name].default_for(model)
    for name, value in overrides.items():
        values[name] = lookup(name).validate(value)
    if model != 'quarter':          # a full params file of the quarter's defaults, say
        for name in VEHICLE_DEFAULTS:
            if values[name] == BY_NAME[name].default:
                values[name] = BY_NAME[name].default_for(model)
    check_consistency(values)
    return values


def parse_assignment(text: str) -> Tuple[str, Any]:
    """Parse one ``name=value`` of the command line's ``--set``."""
    if '=' not in text:
        raise ParameterError(f'--set {text!r}: expected name=value')
    name, _, raw = text.partition('=')
    name = name.strip()
    param = lookup(name)
    return name, param.validate(raw.strip())


def changed(old: Mapping[str, Any], new: Mapping[str, Any]) -> List[str]:
    """Names whose values differ between two resolved parameter sets."""
    return [n for n in BY_NAME if old.get(n) != new.get(n)]
