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

"""The table of a sweep: ``cases.parquet`` and ``cases.csv``, and the index ``by_name/``.

Both are rebuilt from the case directories (:mod:`.store`) at the end of
every run.  One row per case and passage: the case's id and readable name
(:func:`case_name`: its swept values), its status, the swept parameters,
the labels (:data:`LABELS`, what the passage is), the site report's columns
(:func:`report_columns`, what the detector made of it against the truth)
and the numbers of summary.json (:func:`summary_columns`).  A case of
trains has a row per train (:func:`train_row`: :data:`TRAIN_LABELS`, the
train's report, the truth's peaks); every wheel of every passage or train
is a row of ``wheels.parquet`` (:mod:`.wheels`).  ``by_name/``
holds one symbolic link per case, named by :func:`link_name`, to its
directory in ``cases/``.
"""

import os
import re
import shutil
import tempfile
from typing import Any, Dict, List, Mapping, Sequence

from .. import schema
from .rows import row_head
from .store import CASES, read_case, staged_file, SweepDir, usual_mode
from .wheels import collect_wheel_rows

#: The labels of every row (besides the swept parameters), in column order.
LABELS = ('speed_kmh', 'flat_length_mm', 'flat_depth_mm', 'flat_shape', 'rail_psd',
          'random_seed', 'flat_angle_deg', 'vehicle_model', 'sensor_model')
#: The labels of a train's row (vehicle_model train), in column order.
TRAIN_LABELS = ('train', 'speed_kmh', 'cars', 'axle_count', 'mass_t', 'flatted_wheels',
                'longest_flat_mm', 'consist', 'rail_psd', 'random_seed', 'vehicle_model',
                'sensor_model')
#: The train report's numbers in a train's row (``report_<key>``).
TRAIN_REPORT_KEYS = ('worst_car', 'worst_axle', 'worst_peak_load_kN', 'speed_kmh',
                     'truth_speed_kmh', 'measured')
#: The site report's numbers in the table, as the report's keys name them.
REPORT_KEYS = ('peak_load_kN', 'mean_load_kN', 'dynamic_ratio', 'speed_kmh',
               'impact_position_m', 'impact_circumference_deg', 'samples',
               'truth_peak_load_kN', 'truth_mean_load_kN', 'truth_speed_kmh',
               'truth_impact_position_m', 'truth_impact_circumference_deg')
#: The report's columns of every wheel (``report_<key>_<axle>``).
REPORT_AXLE_KEYS = ('level', 'peak_load_kN', 'dynamic_ratio', 'truth_peak_load_kN')
#: The columns of an empty ``cases.parquet`` and ``wheels.parquet``.
CASE_HEAD = ('case_id', 'passage', 'status', 'error', 'case_name')
WHEEL_HEAD = ('case_id', 'passage', 'case_name', 'train', 'car', 'axle', 'axle_in_train')
#: The index of the cases by name.
BY_NAME = 'by_name'
#: Characters a link name keeps; any other becomes '_'.
_UNSAFE = re.compile(r'[^A-Za-z0-9._,=+-]')


def link_name(name: str) -> str:
    """Return a case name as a file name: other characters than ``A-Za-z0-9._,=+-`` become _."""
    text = _UNSAFE.sub('_', name)
    return '_' + text if text.startswith('.') or not text else text


def report_columns(entries: Sequence[Mapping[str, Any]]) -> Dict[str, Any]:
    """Return the table columns of summary.json's ``site_report`` (one entry per wheel).

    ``report_axle``, ``report_level`` and ``report_<key>`` of
    :data:`REPORT_KEYS` are those of the wheel with the highest peak the
    detector measured (the one an alarm is about; its level is the
    passage's worst); then ``report_<key>_<axle>`` of
    :data:`REPORT_AXLE_KEYS` for every wheel, axle 1 first.  Without a
    measured wheel the first are empty and ``report_level`` is ''.
    """
    measured = [e for e in entries if e.get('level')]
    top = max(measured, key=lambda e: e['peak_load_kN']) if measured else {}
    out: Dict[str, Any] = {'report_axle': top.get('axle'), 'report_level': top.get('level', '')}
    for key in REPORT_KEYS:
        out[f'report_{key}'] = top.get(key)
    for entry in entries:
        for key in REPORT_AXLE_KEYS:
            out[f'report_{key}_{entry["axle"]}'] = entry.get(key)
    return out


def summary_columns(summary: Mapping[str, Any]) -> Dict[str, Any]:
    """Return the table columns of one passage summary (summary.json's keys).

    Scalars keep their names; ``peak_pad_force_kN`` becomes
    ``peak_pad_force_kN_<j>`` per sleeper j; the impacts become
    ``impact_count``, ``first_impact_time_s`` and ``first_impact_force_kN``
    (None without an impact); the contact losses ``contact_loss_count`` and
    ``contact_loss_total_s``; ``pad_forces_at_peak_kN`` is left out (the
    sleepers' forces at the instant of the peak, in summary.json).
    """
    out: Dict[str, Any] = {}
    for key, value in summary.items():
        if key == 'peak_pad_force_kN':
            for j, force in value.items():
                out[f'peak_pad_force_kN_{j}'] = force
        elif key == 'impact_times_s':
            out['impact_count'] = len(value)
            out['first_impact_time_s'] = value[0] if value else None
        elif key == 'impact_forces_kN':
            out['first_impact_force_kN'] = value[0] if value else None
        elif key == 'contact_loss_intervals_s':
            out['contact_loss_count'] = len(value)
            out['contact_loss_total_s'] = round(sum(b - a for a, b in value), 9)
        elif isinstance(value, (dict, list)):
            continue
        else:
            out[key] = value
    return out


def train_row(row: Dict[str, Any], p: Mapping[str, Any], summary: Mapping[str, Any]) -> None:
    """Fill a train's row: :data:`TRAIN_LABELS`, the train's report, the truth's peaks."""
    labels = {'speed_kmh': summary.get('speed_kmh', float(p['speed_kmh'])),
              'rail_psd': p['rail_psd'], 'random_seed': p['random_seed'],
              'vehicle_model': p['vehicle_model'], 'sensor_model': p['sensor_model']}
    for name in TRAIN_LABELS:
        row.setdefault(name, labels.get(name, summary.get(name)))
    report = summary.get('report') or {}
    row['report_level'] = report.get('level', '')
    for key in TRAIN_REPORT_KEYS:
        row[f'report_{key}'] = report.get(key)
    row['peak_contact_force_kN'] = summary.get('peak_contact_force_kN')
    for j, force in (summary.get('peak_pad_force_kN') or {}).items():
        row[f'peak_pad_force_kN_{j}'] = force
    for key in ('headway_s', 'first_step', 'sample_phase', 'steps', 'sim_time_s',
                'wall_time_s'):
        row[key] = summary.get(key)


def case_rows(cid: str, data: Mapping[str, Any], swept) -> List[Dict[str, Any]]:
    """Return the rows (one per passage, or per train) of a finished case."""
    p, case = data['params'], data['case']
    angles = case.get('flat_angle_deg') or []
    rows = []
    for k in range(int(case['passages'])):
        row = row_head(cid, data, swept, k)
        summary = data['summaries'][k] if k < len(data['summaries']) else {}
        if p['vehicle_model'] == 'train':
            train_row(row, p, summary)
            rows.append(row)
            continue
        labels = {'speed_kmh': float(p['speed_kmh']),
                  'flat_length_mm': 1e3 * schema.flat_length_m(p),
                  'flat_depth_mm': summary.get('flat_depth_mm'),
                  'flat_shape': p['flat_shape'], 'rail_psd': p['rail_psd'],
                  'random_seed': p['random_seed'],
                  'flat_angle_deg': angles[k] if k < len(angles) else None,
                  'vehicle_model': p['vehicle_model'], 'sensor_model': p['sensor_model']}
        for name in LABELS:
            row.setdefault(name, labels[name])
        row.update(report_columns(summary.get('site_report') or []))
        for key, value in summary_columns(summary).items():
            row.setdefault(key, value)
        rows.append(row)
    return rows


def collect_rows(root: str, swept) -> List[Dict[str, Any]]:
    """Return the rows of every finished case of the sweep in ``root``, by case id, passage."""
    where = SweepDir(root)
    rows: List[Dict[str, Any]] = []
    for cid in sorted(where.finished()):
        rows.extend(case_rows(cid, read_case(where.case(cid)), swept))
    return rows


def rows_to_table(rows: List[Dict[str, Any]], empty: Sequence[str] = CASE_HEAD):
    """Return the rows as a pyarrow Table (columns in order of first appearance).

    Without rows the table has the columns ``empty``, no row.
    """
    import pyarrow as pa
    names: List[str] = []
    seen = set()
    for row in rows:
        for key in row:
            if key not in seen:
                seen.add(key)
                names.append(key)
    if not names:
        names = list(empty)
    columns = {}
    for name in names:
        values = [row.get(name) for row in rows]
        if name == 'passage':
            columns[name] = pa.array(values, type=pa.int64())
        elif name in ('case_id', 'case_name', 'status', 'error') or not rows:
            columns[name] = pa.array(values, type=pa.string())
        else:
            kinds = {type(v) for v in values if v is not None}
            if kinds and kinds <= {int, float}:
                values = [None if v is None else float(v) for v in values] \
                    if float in kinds else values
            columns[name] = pa.array(values)
    return pa.table(columns)


def write_index(root: str, rows: Sequence[Mapping[str, Any]]) -> None:
    """Rebuild ``by_name/``: a link ``by_name/<name>`` to ``../cases/<case_id>`` per case.

    Built beside it and swapped in whole.  Two names that are one file name
    (after :func:`link_name`) get their case id appended.
    """
    names: Dict[str, str] = {}
    for row in rows:
        names.setdefault(row['case_id'], link_name(row['case_name'] or row['case_id']))
    taken: Dict[str, int] = {}
    for name in names.values():
        taken[name] = taken.get(name, 0) + 1
    tmp = tempfile.mkdtemp(prefix=f'.{BY_NAME}.tmp-', dir=root)
    try:
        usual_mode(tmp)
        for cid, name in names.items():
            if taken[name] > 1:
                name = f'{name}~{cid}'
            os.symlink(os.path.join('..', CASES, cid), os.path.join(tmp, name))
        index = os.path.join(root, BY_NAME)
        if os.path.isdir(index) and not os.path.islink(index):
            aside = tempfile.mkdtemp(prefix=f'.{BY_NAME}.old-', dir=root)
            os.rename(index, os.path.join(aside, BY_NAME))
            os.rename(tmp, index)
            shutil.rmtree(aside, ignore_errors=True)
        else:
            os.rename(tmp, index)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def write_table(root: str, swept):
    """Rebuild ``cases.parquet``, ``cases.csv``, ``wheels.*`` and ``by_name/`` from the cases.

    Returns the table.
    """
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq
    rows = collect_rows(root, swept)
    table = rows_to_table(rows)
    wheels = rows_to_table(collect_wheel_rows(root, swept), WHEEL_HEAD)
    where = SweepDir(root)
    for data, parquet, csv in ((table, where.table, where.csv),
                               (wheels, where.wheels, where.wheels_csv)):
        for path, write in ((parquet, pq.write_table), (csv, pacsv.write_csv)):
            staged_file(path, lambda tmp, write=write, data=data: write(data, tmp))
    write_index(root, rows)
    return table


def failed_cases(table) -> int:
    """Return how many cases of a table failed."""
    ids = table.column('case_id').to_pylist()
    status = table.column('status').to_pylist()
    return len({cid for cid, state in zip(ids, status) if state == 'failed'})


def load_cases(root: str):
    """Return the table of the sweep in ``root`` (``cases.parquet``) as a pyarrow Table.

    ``table.to_pandas()`` gives a pandas DataFrame (pandas is not required
    here); ``table.column(name).to_numpy()`` one column.
    """
    import pyarrow.parquet as pq
    return pq.read_table(SweepDir(root).table)
