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

"""The sweep directory: its description, one directory per case, the table.

Layout (docs/DATASETS.md)::

    DIR/sweep.yaml          the grid, the base parameters, passages, bags,
                            versions; written by the first run, checked by
                            every rerun
    DIR/cases/<case_id>/    one finished case: params.yaml, case.json,
                            summary.json (or error.txt), with --bags bag/
    DIR/cases.parquet       one row per case and passage, rebuilt from the
    DIR/cases.csv           case directories at the end of every run

``case_id`` is the first 16 hex digits of the SHA-256 of the canonical JSON
of the resolved parameters and the number of passages.  A case directory is
made as ``cases/.tmp-<case_id>-*`` and renamed when complete: a case is
finished when ``cases/<case_id>/`` exists.

``summary.json`` is, for one passage, exactly the file ``wheelflat-sim run``
writes; for K > 1 passages it is the JSON list of the K passages'
summaries, in order (passage k is the k-th passage of one Simulation, as
``record --passages K`` runs them).  ``case.json`` holds the case id, the
passages and the entry flat angle of each passage actually used.
"""

import datetime
import hashlib
import json
import os
import shutil
import subprocess
import tempfile
from typing import Any, Dict, List, Mapping, Optional

import yaml

from .. import __version__, schema

FORMAT = 'wheelflat_ros sweep 1'
SPEC = 'sweep.yaml'
CASES = 'cases'
TABLE = 'cases.parquet'
CSV = 'cases.csv'
CASE_FILE = 'case.json'
SUMMARY = 'summary.json'
ERROR = 'error.txt'
PARAMS = 'params.yaml'
BAG = 'bag'
TMP_PREFIX = '.tmp-'
#: What the rerun must match for a sweep directory to be the same sweep.
SAME_SWEEP_KEYS = ('grid', 'base', 'passages', 'bags')
#: The labels of every row (besides the swept parameters), in column order.
LABELS = ('speed_kmh', 'flat_length_mm', 'flat_depth_mm', 'flat_shape', 'rail_psd',
          'random_seed', 'flat_angle_deg')
LIBRARIES = ('numba', 'numpy', 'dask', 'distributed', 'pyarrow', 'rosbags')


def case_id(params: Mapping[str, Any], passages: int) -> str:
    """Return the id of a case: 16 hex digits of the hash of its resolved parameters."""
    text = json.dumps({'params': dict(params), 'passages': int(passages)}, sort_keys=True,
                      allow_nan=False, separators=(',', ':'))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def base_of(params: Mapping[str, Any]) -> Dict[str, Any]:
    """Return the resolved parameters that differ from the schema's defaults."""
    defaults = schema.defaults()
    return {name: value for name, value in params.items() if defaults.get(name) != value}


def _commit() -> str:
    """Return the git commit of the package's source tree, or 'unknown'."""
    here = os.path.dirname(os.path.abspath(__file__))
    try:
        done = subprocess.run(['git', 'rev-parse', 'HEAD'], cwd=here, capture_output=True,
                              text=True, timeout=5, check=True)
        return done.stdout.strip() or 'unknown'
    except (OSError, subprocess.SubprocessError):
        return 'unknown'


def _versions() -> Dict[str, str]:
    from importlib import metadata
    out = {}
    for name in LIBRARIES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = 'not installed'
    return out


def describe(grid, base, passages: int, bags: bool, cases: int) -> Dict[str, Any]:
    """Return the contents of ``sweep.yaml`` for a new sweep."""
    return {
        'format': FORMAT,
        'grid': {name: list(values) for name, values in grid.items()},
        'base': dict(base),
        'passages': int(passages),
        'bags': bool(bags),
        'cases': int(cases),
        'created': datetime.datetime.now(datetime.timezone.utc).isoformat(timespec='seconds'),
        'wheelflat_ros': __version__,
        'commit': _commit(),
        'libraries': _versions(),
    }


def _normal(value):
    """Return ``value`` as a YAML round trip gives it back (for comparisons)."""
    return yaml.safe_load(yaml.safe_dump(value))


def atomic_write(path: str, text: str) -> None:
    """Write ``text`` into ``path`` through a temporary sibling and a rename."""
    folder = os.path.dirname(path)
    fd, tmp = tempfile.mkstemp(prefix=f'.{os.path.basename(path)}.', suffix='.tmp', dir=folder)
    try:
        with os.fdopen(fd, 'w', encoding='utf-8') as stream:
            stream.write(text)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def differs(spec: Mapping[str, Any], existing: Mapping[str, Any]) -> Optional[str]:
    """Return the first key of :data:`SAME_SWEEP_KEYS` where two sweeps differ, or None."""
    if not isinstance(existing, dict) or existing.get('format') != FORMAT:
        return 'format'
    for key in SAME_SWEEP_KEYS:
        if _normal(spec[key]) != existing.get(key):
            return key
    return None


class SweepDir:
    """The paths of a sweep directory."""

    def __init__(self, root: str):
        self.root = root
        self.spec = os.path.join(root, SPEC)
        self.cases = os.path.join(root, CASES)
        self.table = os.path.join(root, TABLE)
        self.csv = os.path.join(root, CSV)

    def case(self, cid: str) -> str:
        """Return the directory of case ``cid``."""
        return os.path.join(self.cases, cid)

    def read_spec(self) -> Optional[Dict[str, Any]]:
        """Return ``sweep.yaml`` (None if there is none)."""
        if not os.path.exists(self.spec):
            return None
        with open(self.spec, encoding='utf-8') as stream:
            return yaml.safe_load(stream)

    def create(self, spec: Mapping[str, Any]) -> None:
        """Make the directory and write ``sweep.yaml`` (once)."""
        os.makedirs(self.cases, exist_ok=True)
        if not os.path.exists(self.spec):
            head = '# A wheelflat_ros parameter sweep (wheelflat-sim sweep; docs/DATASETS.md)\n'
            atomic_write(self.spec, head + yaml.safe_dump(dict(spec), sort_keys=False))

    def finished(self) -> set:
        """Return the ids of the finished cases."""
        if not os.path.isdir(self.cases):
            return set()
        return {n for n in os.listdir(self.cases)
                if not n.startswith('.') and os.path.isdir(os.path.join(self.cases, n))}

    def clean(self) -> int:
        """Remove the temporary case directories of killed runs; return how many."""
        removed = 0
        if os.path.isdir(self.cases):
            for name in os.listdir(self.cases):
                if name.startswith(TMP_PREFIX):
                    shutil.rmtree(os.path.join(self.cases, name), ignore_errors=True)
                    removed += 1
        return removed


def begin_case(root: str, cid: str) -> str:
    """Return a new temporary directory for case ``cid`` (see :func:`commit_case`)."""
    folder = os.path.join(root, CASES)
    os.makedirs(folder, exist_ok=True)
    tmp = tempfile.mkdtemp(prefix=f'{TMP_PREFIX}{cid}-', dir=folder)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o777 & ~umask)
    return tmp


def commit_case(root: str, cid: str, tmp: str) -> bool:
    """Rename ``tmp`` to the case directory; False if another run finished it first."""
    try:
        os.rename(tmp, os.path.join(root, CASES, cid))
        return True
    except OSError:
        if os.path.isdir(os.path.join(root, CASES, cid)):
            shutil.rmtree(tmp, ignore_errors=True)
            return False
        raise


# -- the table -----------------------------------------------------------------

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


def _read_json(path: str):
    with open(path, encoding='utf-8') as stream:
        return json.load(stream)


def read_case(folder: str) -> Dict[str, Any]:
    """Return a finished case: ``params``, ``case`` (case.json), ``summaries``, ``error``."""
    with open(os.path.join(folder, PARAMS), encoding='utf-8') as stream:
        params = yaml.safe_load(stream)[schema.NODE_NAME]['ros__parameters']
    case = _read_json(os.path.join(folder, CASE_FILE))
    error = None
    summaries: List[Dict[str, Any]] = []
    if os.path.exists(os.path.join(folder, ERROR)):
        with open(os.path.join(folder, ERROR), encoding='utf-8') as stream:
            error = stream.read().strip()
    else:
        data = _read_json(os.path.join(folder, SUMMARY))
        summaries = data if isinstance(data, list) else [data]
    return {'params': params, 'case': case, 'summaries': summaries, 'error': error}


def case_rows(cid: str, data: Mapping[str, Any], swept) -> List[Dict[str, Any]]:
    """Return the rows (one per passage) of a finished case."""
    p, case = data['params'], data['case']
    angles = case.get('flat_angle_deg') or []
    rows = []
    for k in range(int(case['passages'])):
        row: Dict[str, Any] = {'case_id': cid, 'passage': k,
                               'status': 'failed' if data['error'] is not None else 'ok',
                               'error': data['error'] or ''}
        for name in swept:
            row[name] = p.get(name)
        summary = data['summaries'][k] if k < len(data['summaries']) else {}
        labels = {'speed_kmh': float(p['speed_kmh']),
                  'flat_length_mm': 1e3 * schema.flat_length_m(p),
                  'flat_depth_mm': summary.get('flat_depth_mm'),
                  'flat_shape': p['flat_shape'], 'rail_psd': p['rail_psd'],
                  'random_seed': p['random_seed'],
                  'flat_angle_deg': angles[k] if k < len(angles) else None}
        for name in LABELS:
            row.setdefault(name, labels[name])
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


def rows_to_table(rows: List[Dict[str, Any]]):
    """Return the rows as a pyarrow Table (columns in order of first appearance)."""
    import pyarrow as pa
    names: List[str] = []
    seen = set()
    for row in rows:
        for key in row:
            if key not in seen:
                seen.add(key)
                names.append(key)
    if not names:
        names = ['case_id', 'passage', 'status', 'error']
    columns = {}
    for name in names:
        values = [row.get(name) for row in rows]
        if name == 'passage':
            columns[name] = pa.array(values, type=pa.int64())
        elif name in ('case_id', 'status', 'error'):
            columns[name] = pa.array(values, type=pa.string())
        else:
            kinds = {type(v) for v in values if v is not None}
            if kinds and kinds <= {int, float}:
                values = [None if v is None else float(v) for v in values] \
                    if float in kinds else values
            columns[name] = pa.array(values)
    return pa.table(columns)


def write_table(root: str, swept):
    """Rebuild ``cases.parquet`` and ``cases.csv`` from the case directories; return the table."""
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq
    table = rows_to_table(collect_rows(root, swept))
    where = SweepDir(root)
    for path, write in ((where.table, pq.write_table), (where.csv, pacsv.write_csv)):
        fd, tmp = tempfile.mkstemp(prefix=f'.{os.path.basename(path)}.', suffix='.tmp',
                                   dir=root)
        os.close(fd)
        try:
            write(table, tmp)
            os.replace(tmp, path)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise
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
    return pq.read_table(os.path.join(root, TABLE))
