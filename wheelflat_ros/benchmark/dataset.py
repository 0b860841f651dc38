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

"""The detector benchmark's dataset: drawn trains, run as the cases of a sweep, and its tables.

Layout (docs/BENCHMARK.md, "The dataset")::

    DIR/dataset.yaml        the preset (its distributions), the seed, the trains,
                            the versions; written by the first run, checked by
                            every rerun (more trains extend the dataset)
    DIR/trains/train_NNNNN.yaml   each train's consist (a train file)
    DIR/cases/<case_id>/    each train's case, as a sweep writes it: params.yaml,
                            case.json, summary.json, bag/ (zstd MCAP)
    DIR/trains.parquet      one row per train (and .csv)
    DIR/wheels.parquet      one row per wheel passage, with its labels and
                            split (and .csv)

Each train is one case of one train under ``vehicle_model: train``
(:func:`.presets.draw_train` gives its consist and parameters), so the
sweep's engine runs them (:mod:`wheelflat_ros.sweep.engine`): in this
process, on a LocalCluster or at a scheduler, resumable (a finished
case is never run again), a failing train recorded and the others run.
"""

import datetime
import hashlib
import json
import os
from dataclasses import asdict, dataclass
from typing import Any, Dict, Iterator, List, Mapping, Optional, Sequence

import yaml

from .presets import DrawnTrain, draw_trains, Preset, train_file_text
from .. import __version__, schema
from ..sweep import store
from ..sweep.table import case_rows, rows_to_table
from ..sweep.wheels import wheel_rows

FORMAT = 'wheelflat_ros dataset 1'
SPEC = 'dataset.yaml'
TRAINS = 'trains'
TRAIN_TABLE, TRAIN_CSV = 'trains.parquet', 'trains.csv'
WHEEL_TABLE, WHEEL_CSV = store.WHEELS, store.WHEELS_CSV
#: The drawn parameters a train's row and its wheels' rows carry (besides the train's labels).
DRAWN = ('sensor_seed', 'sample_rate_hz', 'first_train_delay_s', 'rail_psd', 'rail_psd_seed',
         'weld_dip_depth_mm', 'rounded_flat_depth_mm')
#: The first columns of the tables, in order.
TRAIN_HEAD = ('train', 'split', 'track_class', 'status', 'error', 'case_id', 'train_file')
WHEEL_HEAD = ('train', 'car', 'axle', 'axle_in_train', 'split', 'track_class', 'case_id')


@dataclass(frozen=True)
class PlannedTrain:
    """A drawn train with its case: the resolved parameters, the case id, the train file."""

    drawn: DrawnTrain
    path: str
    params: Dict[str, Any]
    case_id: str


class DatasetError(ValueError):
    """A dataset directory that cannot take this run (one line)."""


def train_path(root: str, index: int) -> str:
    """Return the path of train ``index``'s file in the dataset ``root``."""
    return os.path.join(os.path.abspath(root), TRAINS, f'train_{index:05d}.yaml')


def drawn_case_id(preset: Preset, seed: int, drawn: DrawnTrain) -> str:
    """Return a train's case id: 16 hex digits of the SHA-256 of what was drawn for it.

    Of the draw alone (the preset, the seed, the train's consist and
    parameters), not of the resolved parameters: a dataset moved to
    another directory, or read by a version of the package with more
    parameters, still finds its finished trains.
    """
    text = json.dumps({'format': FORMAT, 'preset': asdict(preset), 'seed': int(seed),
                       'train': drawn.index, 'vehicles': list(drawn.vehicles),
                       'params': drawn.params}, sort_keys=True)
    return hashlib.sha256(text.encode('utf-8')).hexdigest()[:16]


def plan(root: str, preset: Preset, seed: int, count: int) -> List[PlannedTrain]:
    """Return the first ``count`` trains of the dataset with their cases' parameters.

    Raises ParameterError (one line) if the schema refuses a drawn set.
    """
    out = []
    for drawn in draw_trains(preset, seed, count):
        path = train_path(root, drawn.index)
        values = dict(drawn.params, vehicle_model='train', train_file=path)
        params = schema.resolve(values)
        out.append(PlannedTrain(drawn, path, params, drawn_case_id(preset, seed, drawn)))
    return out


def describe(preset: Preset, seed: int, count: int) -> Dict[str, Any]:
    """Return the contents of ``dataset.yaml`` for a new dataset."""
    return {
        'format': FORMAT,
        'preset': asdict(preset),
        'seed': int(seed),
        'trains': int(count),
        'created': datetime.datetime.now(datetime.timezone.utc).isoformat(timespec='seconds'),
        'wheelflat_ros': __version__,
        'commit': store._commit(),
        'libraries': store._versions(),
    }


def read_spec(root: str) -> Optional[Dict[str, Any]]:
    """Return ``DIR/dataset.yaml`` (None if there is none)."""
    path = os.path.join(root, SPEC)
    if not os.path.exists(path):
        return None
    with open(path, encoding='utf-8') as stream:
        return yaml.safe_load(stream)


def check_existing(root: str, spec: Mapping[str, Any]) -> None:
    """Refuse a directory holding another dataset, or this one with more trains than asked."""
    old = read_spec(root)
    if old is None:
        if os.path.isdir(root) and [n for n in os.listdir(root) if n != '.lock']:
            raise DatasetError('exists, is not empty and holds no dataset (no dataset.yaml); '
                               'choose a new or empty directory')
        return
    if not isinstance(old, dict) or old.get('format') != FORMAT:
        raise DatasetError(f"its {SPEC} is not a wheelflat_ros dataset's")
    for key in ('preset', 'seed'):
        if store._normal(old.get(key)) != store._normal(spec[key]):
            raise DatasetError(f'holds a dataset of another {key} ({SPEC}); rerun its own '
                               'command to resume it, or choose a new DIR')
    if int(old.get('trains', 0)) > spec['trains']:
        raise DatasetError(f"holds {old['trains']} trains; give --trains {old['trains']} or "
                           'more to resume or extend it')


def write_spec(root: str, spec: Mapping[str, Any]) -> None:
    """Write ``dataset.yaml`` (keeping the first run's stamps when it extends the dataset)."""
    old = read_spec(root)
    if old is not None:
        spec = dict(old, trains=spec['trains'])
    head = ('# A wheelflat_ros detector-benchmark dataset (wheelflat-sim dataset; '
            'docs/BENCHMARK.md)\n')
    store.atomic_write(os.path.join(root, SPEC),
                       head + yaml.safe_dump(store._normal(dict(spec)), sort_keys=False))


def write_train_files(root: str, trains: Sequence[PlannedTrain], preset: Preset,
                      seed: int) -> None:
    """Write each train's file (staged, so a killed run leaves none half-written)."""
    os.makedirs(os.path.join(root, TRAINS), exist_ok=True)
    for train in trains:
        text = train_file_text(train.drawn, seed, preset)
        if os.path.exists(train.path):
            with open(train.path, encoding='utf-8') as stream:
                if stream.read() == text:
                    continue
        store.atomic_write(train.path, text)


def _labels(train: PlannedTrain) -> Dict[str, Any]:
    p = train.params
    return {name: p[name] for name in DRAWN}


def finished_cases(root: str, trains: Sequence[PlannedTrain]) -> Iterator[tuple]:
    """Yield (train, its case's data: store.read_case) of every finished train, in order."""
    where = store.SweepDir(root)
    done = where.finished()
    for train in trains:
        if train.case_id in done:
            yield train, store.read_case(where.case(train.case_id))


def train_table_rows(root: str, trains: Sequence[PlannedTrain]) -> List[Dict[str, Any]]:
    """Return one row per finished train: its labels, then its case's train row."""
    rows = []
    for train, data in finished_cases(root, trains):
        (row,) = case_rows(train.case_id, data, ()) or [{}]
        head = {'train': train.drawn.index, 'split': train.drawn.split,
                'track_class': train.drawn.track_class, 'status': row.get('status'),
                'error': row.get('error'), 'case_id': train.case_id,
                'train_file': os.path.relpath(train.path, root)}
        for key in ('case_id', 'passage', 'status', 'error', 'case_name', 'train'):
            row.pop(key, None)
        rows.append({**head, **_labels(train), **row})
    return rows


def wheel_table_rows(root: str, trains: Sequence[PlannedTrain]) -> List[Dict[str, Any]]:
    """Return one row per wheel of every finished train, with the train's labels and split."""
    rows = []
    for train, data in finished_cases(root, trains):
        for row in wheel_rows(train.case_id, data, ()):
            head = {'train': train.drawn.index, 'car': row.pop('car'), 'axle': row.pop('axle'),
                    'axle_in_train': row.pop('axle_in_train'), 'split': train.drawn.split,
                    'track_class': train.drawn.track_class, 'case_id': train.case_id}
            for key in ('case_id', 'passage', 'case_name', 'train'):
                row.pop(key, None)
            rows.append({**head, **row, **_labels(train)})
    return rows


def write_tables(root: str, trains: Sequence[PlannedTrain]):
    """Rebuild ``trains.parquet``/``.csv`` and ``wheels.parquet``/``.csv``; return both tables."""
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq
    tables = (rows_to_table(train_table_rows(root, trains), TRAIN_HEAD),
              rows_to_table(wheel_table_rows(root, trains), WHEEL_HEAD))
    for table, (parquet, csv) in zip(tables, ((TRAIN_TABLE, TRAIN_CSV),
                                              (WHEEL_TABLE, WHEEL_CSV))):
        for name, write in ((parquet, pq.write_table), (csv, pacsv.write_csv)):
            store.staged_file(os.path.join(root, name),
                              lambda tmp, write=write, table=table: write(table, tmp))
    return tables
