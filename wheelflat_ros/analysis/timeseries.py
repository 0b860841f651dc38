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

"""The recorded time series of a run as ``timeseries.npz``.

One array per :data:`~wheelflat_ros.solver.record.CHANNELS` entry, under the
channel's name (one row per time step; the vehicle channels have 4 columns,
m_bg1..m_bg4, the sleeper channels one column per sleeper, the rail
sensors one per shear bridge or accelerometer), plus ``sleeper_numbers``,
the 1-based number of each sleeper column.  SI units,
forces compression positive, motions positive upwards (docs/OUTPUTS.md).
"""

import os
from typing import Tuple

import numpy as np

from ..solver.record import channel_layout, CHANNELS, n_columns, Record, SENSOR_WIDTHS

FILE_NAME = 'timeseries.npz'


def write_timeseries(record: Record, path: str) -> None:
    """Write ``record`` to the compressed file ``path`` (.npz).

    A channel of every wheel (width 'W' or 'V' in solver.record) has a wheel
    axis after the time axis when there are several wheels, axle 1 first:
    (n, wheels) and (n, wheels, 4); with one wheel, (n,) and (n, 4).
    """
    arrays = {}
    for ch in CHANNELS:
        if ch.width in ('W', 'V') and record.n_wheels > 1:
            arrays[ch.name] = np.ascontiguousarray(record.every_wheel(ch.name))
        else:
            arrays[ch.name] = np.ascontiguousarray(getattr(record, ch.name))
    n_sleepers = record.pad_force.shape[1]
    arrays['sleeper_numbers'] = np.arange(1, n_sleepers + 1, dtype=np.int64)
    with open(path, 'wb') as stream:
        np.savez_compressed(stream, **arrays)


def read_timeseries(path: str) -> Tuple[Record, np.ndarray]:
    """Read a file of :func:`write_timeseries`: ``(record, sleeper_numbers)``.

    Raises ValueError if a channel is missing.
    """
    with np.load(os.fspath(path), allow_pickle=False) as data:
        missing = [name for name, *_ in CHANNELS if name not in data.files]
        if missing or 'sleeper_numbers' not in data.files:
            raise ValueError(f'{path}: not a wheelflat_ros time series (missing '
                             f"{', '.join(missing or ['sleeper_numbers'])})")
        if data['contact_force'].ndim == 1:
            record = Record(**{name: data[name] for name, *_ in CHANNELS})
            return record, data['sleeper_numbers']
        n, n_wheels = data['contact_force'].shape
        sizes = dict(n_sleepers=data['sleeper_numbers'].shape[0], n_wheels=n_wheels,
                     **{count: data[ch.name].shape[1] for ch in CHANNELS
                        for width, count in SENSOR_WIDTHS.items() if ch.width == width})
        rows = np.empty((n, n_columns(**sizes)))
        for w in range(n_wheels):
            layout = channel_layout(wheel=w, **sizes)
            for ch in CHANNELS:
                value = data[ch.name]
                if ch.width in ('W', 'V'):
                    value = value[:, w]
                rows[:, layout[ch.name]] = value.reshape(n, -1)
        return Record.from_rows(rows, **sizes), data['sleeper_numbers']
