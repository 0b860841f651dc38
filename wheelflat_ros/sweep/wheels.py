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

"""The wheels of a sweep: ``wheels.parquet`` and ``wheels.csv``, one row per wheel passage.

Every wheel that crossed the site in a finished case is one row, whatever
the vehicle model: the quarter model's one wheel per passage, the wagon's
four, each wheel of each train.  A row holds the case (id, name, the swept
values), which passage or train and which wheel (``car``, ``axle`` in its
car, ``axle_in_train``), what the wheel was (:data:`WHEEL_LABELS`: its
flat, its load, the speed, the track, the sensors), what the site's
detector reported of it (``report_level`` and ``report_<key>`` of
:data:`WHEEL_REPORT_KEYS`, the truth beside each) and the truth of the
whole passage (``peak_contact_force_kN``).  A failed case has no wheel rows.
"""

from typing import Any, Dict, List, Mapping, Optional, Sequence

from .rows import row_head
from .store import read_case, SweepDir

#: What a wheel was, in column order (after the case, passage and wheel columns).
WHEEL_LABELS = ('speed_kmh', 'load', 'static_load_kN', 'flat_length_mm', 'flat_depth_mm',
                'flat_shape', 'flat_angle_deg', 'sample_phase', 'rail_psd', 'random_seed',
                'sensor_model', 'vehicle_model')
#: The site report's numbers of a wheel (``report_<key>``), as the report's keys name them.
WHEEL_REPORT_KEYS = ('peak_load_kN', 'mean_load_kN', 'dynamic_ratio', 'speed_kmh',
                     'impact_position_m', 'impact_circumference_deg', 'samples',
                     'truth_peak_load_kN', 'truth_mean_load_kN', 'truth_speed_kmh',
                     'truth_impact_position_m', 'truth_impact_circumference_deg')


def _report(row: Dict[str, Any], entry: Mapping[str, Any]) -> None:
    row['report_level'] = entry.get('level', '')
    for key in WHEEL_REPORT_KEYS:
        row[f'report_{key}'] = entry.get(key)


def _train_wheels(head: Dict[str, Any], p: Mapping[str, Any],
                  summary: Mapping[str, Any]) -> List[Dict[str, Any]]:
    rows = []
    for wheel in summary.get('wheels') or []:
        row = dict(head, train=summary.get('train'), car=wheel['car'], axle=wheel['axle'],
                   axle_in_train=wheel['axle_in_train'])
        labels = dict(wheel, speed_kmh=summary.get('speed_kmh'),
                      sample_phase=summary.get('sample_phase'), rail_psd=p['rail_psd'],
                      random_seed=p['random_seed'], sensor_model=p['sensor_model'],
                      vehicle_model=p['vehicle_model'])
        for name in WHEEL_LABELS:
            row[name] = labels.get(name)
        _report(row, wheel)
        row['peak_contact_force_kN'] = wheel.get('peak_contact_force_kN')
        rows.append(row)
    return rows


def _vehicle_wheels(head: Dict[str, Any], p: Mapping[str, Any], summary: Mapping[str, Any],
                    angles: Optional[Sequence[float]]) -> List[Dict[str, Any]]:
    reports = {entry.get('axle'): entry for entry in summary.get('site_report') or []}
    rows = []
    for wheel in summary.get('axles') or []:
        a = int(wheel['axle'])
        row = dict(head, train=None, car=1, axle=a, axle_in_train=a)
        length = wheel.get('flat_length_mm')
        labels = {'speed_kmh': float(p['speed_kmh']), 'load': '',
                  'static_load_kN': wheel.get('static_contact_force_kN'),
                  'flat_length_mm': length, 'flat_depth_mm': wheel.get('flat_depth_mm'),
                  'flat_shape': p['flat_shape'] if length else '',
                  'flat_angle_deg': angles[a - 1] if angles and a <= len(angles) else None,
                  'sample_phase': 0.0,      # the report samples a passage from its first step
                  'rail_psd': p['rail_psd'], 'random_seed': p['random_seed'],
                  'sensor_model': p['sensor_model'], 'vehicle_model': p['vehicle_model']}
        for name in WHEEL_LABELS:
            row[name] = labels[name]
        _report(row, reports.get(a, {}))
        row['peak_contact_force_kN'] = wheel.get('peak_contact_force_kN')
        rows.append(row)
    return rows


def wheel_rows(cid: str, data: Mapping[str, Any], swept) -> List[Dict[str, Any]]:
    """Return the rows of every wheel of a finished case (none if it failed)."""
    if data['error'] is not None:
        return []
    p, case = data['params'], data['case']
    per_wheel = case.get('flat_angles_deg') or []
    rows: List[Dict[str, Any]] = []
    for k, summary in enumerate(data['summaries']):
        head = row_head(cid, data, swept, k)
        del head['status'], head['error']
        if p['vehicle_model'] == 'train':
            rows.extend(_train_wheels(head, p, summary))
        else:
            rows.extend(_vehicle_wheels(head, p, summary,
                                        per_wheel[k] if k < len(per_wheel) else None))
    return rows


def collect_wheel_rows(root: str, swept) -> List[Dict[str, Any]]:
    """Return the wheel rows of every finished case in ``root``, by case id, passage, axle."""
    where = SweepDir(root)
    rows: List[Dict[str, Any]] = []
    for cid in sorted(where.finished()):
        rows.extend(wheel_rows(cid, read_case(where.case(cid)), swept))
    return rows
