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

"""The site's wheel impact load report of a whole train: every wheel, car by car.

A train runs over the site in the model's wagon slots
(:mod:`wheelflat_ros.solver.train`): a slot's wheel channels belong to
one train wheel after another, and the passage's slot map says which at
each recorded row.  :class:`TrainReporter` gathers the samples and the
truth of every slot, and gives each train wheel the samples of the slot
holding it, its position NaN at every other sample: the detector's gate
(a sample counts for a wheel whose centre is in a bridge segment) and the
bridges' crossing search both ignore a NaN position, so the detector is
:func:`~wheelflat_ros.wayside.report.wheel_report` unchanged.  The truth
is the slot's likewise, with the wheel's own static load and the train's
speed.

:class:`TrainReport` holds one :class:`TrainWheelReport` per axle, front to
back (the wheel's report with its car, its axle in the car, the car's load
and the axle's flat), and the train's summary: its speed as measured (the
median of its wheels'), the worst level and where.  No ROS import.
"""

import math
from typing import List, NamedTuple, Optional

import numpy as np

from .report import (as_rows, chunk_peaks, joined_peaks, LEVELS, site_of, wheel_report,
                     WheelReport)

#: Axles of every vehicle of a train (the four-axle wagon).
AXLES_PER_CAR = 4


class TrainWheelReport(NamedTuple):
    """One train wheel's report: the detector's (``wheel``) and where it is in the train."""

    car: int                   # 1 the train's first vehicle
    axle_in_car: int           # 1..4
    load: str                  # the car's: 'loaded', 'empty' or 'mass'
    flat_length_mm: float      # the consist's flat on this axle (0: none)
    wheel: WheelReport         # its ``axle`` is the axle in the train, 1 the first

    @property
    def axle_in_train(self) -> int:
        """Return the axle's number in the train (1 the first)."""
        return self.wheel.axle

    @property
    def level(self) -> str:
        """Return the wheel's alarm level, empty when it was not measured."""
        return self.wheel.level

    def key_values(self):
        """Return car, axle (in the car), axle_in_train, the car's data, then the wheel's."""
        return ([('car', self.car), ('axle', self.axle_in_car),
                 ('axle_in_train', self.axle_in_train), ('load', self.load),
                 ('flat_length_mm', float(self.flat_length_mm))]
                + [(k, v) for k, v in self.wheel.key_values() if k != 'axle'])

    def line(self) -> str:
        """Return the report in one line, the wheel named by car and axle."""
        rest = self.wheel.line().split(': ', 1)[1]
        return f'car {self.car} axle {self.axle_in_car} (axle {self.axle_in_train}): {rest}'


class TrainReport(NamedTuple):
    """A train's passage over the site: its wheels' reports and their summary."""

    train: int                 # the train's number
    wheels: List[TrainWheelReport]   # front to back
    cars: int
    axle_count: int
    speed_kmh: float           # the median of the measured wheels' speeds (NaN: none)
    truth_speed_kmh: float
    level: str                 # the worst wheel's ('' when no wheel was measured)
    worst_car: int             # the worst wheel's car and axle in it (0: none measured)
    worst_axle: int
    worst_peak_load_kn: float  # its detected peak load
    measured: int              # wheels the site measured

    def key_values(self):
        """Return the summary's numbers as (key, value) pairs (kN spelt so)."""
        return [(name.replace('_kn', '_kN'), getattr(self, name))
                for name in self._fields if name not in ('train', 'wheels', 'level')]

    def line(self) -> str:
        """Return the summary in one line."""
        head = f'train {self.train}: {self.cars} cars, {self.axle_count} axles'
        if not self.level:
            return f'{head}; no wheel measured'
        return (f'{head}, {self.speed_kmh:.1f} km/h; worst {self.level} at car '
                f'{self.worst_car} axle {self.worst_axle} '
                f'({self.worst_peak_load_kn:.0f} kN); {self.measured} wheels measured')


def train_summary(train: int, wheels: List[TrainWheelReport], cars: int,
                  truth_speed_kmh: float) -> TrainReport:
    """Return the :class:`TrainReport` of a train's wheel reports, front to back.

    The worst wheel has the highest level and, among those, the highest
    detected peak load.
    """
    measured = [r for r in wheels if r.level]
    speeds = [r.wheel.speed_kmh for r in measured if math.isfinite(r.wheel.speed_kmh)]
    speed = float(np.median(speeds)) if speeds else math.nan
    if not measured:
        return TrainReport(train, wheels, cars, len(wheels), speed, truth_speed_kmh, '',
                           0, 0, math.nan, 0)
    worst = max(measured, key=lambda r: (LEVELS.index(r.level), r.wheel.peak_load_kn))
    return TrainReport(train, wheels, cars, len(wheels), speed, truth_speed_kmh, worst.level,
                       worst.car, worst.axle_in_car, worst.wheel.peak_load_kn, len(measured))


class TrainReporter:
    """Collects a train passage's samples, truth and slot maps; :meth:`reports` reports it.

    ``passage`` is the :class:`~wheelflat_ros.solver.train.TrainPassage`
    (its consist, its wheels' static loads, its model's speed and its
    index, the train's number unless ``train`` is given); ``model`` the
    model whose site it crosses (its bridges).
    """

    def __init__(self, params, model, passage, train: Optional[int] = None):
        self.site = site_of(params, model)
        self.thresholds = (params['report_warn_kn'], params['report_error_kn'])
        self.consist = passage.consist
        self.loads = np.asarray(passage.wheels.loads, dtype=np.float64)
        self.speed = passage.model.speed
        self.train = passage.index if train is None else train
        self.n_slots = model.n_wheels
        self._samples = []      # per chunk: t, x (m, W), held (m, W), shear, cells
        self._truth = []        # per chunk: x, contact force, flat angle, held (n, W)
        self._peaks = []        # per chunk: the peak-hold shear and cells, or None

    def add(self, record, slot_map, chunk) -> None:
        """Add one chunk: its ``record`` and ``slot_map`` (one row each), its samples.

        Each sample is the record's row of the same time (make_chunk picks
        its samples from the record's rows).
        """
        slot_map = np.asarray(slot_map)
        t_record = np.asarray(record.t, dtype=np.float64)
        if slot_map.shape != (t_record.size, self.n_slots):
            raise ValueError(f'a slot map of {t_record.size} rows by {self.n_slots} '
                             f'slots needed, got {slot_map.shape}')
        t = np.asarray(chunk.t, dtype=np.float64)
        rows = np.searchsorted(t_record, t)
        if t.size and (rows.max() >= t_record.size or
                       not np.array_equal(t_record[rows], t)):
            raise ValueError("the chunk's samples are not rows of its record")
        n = t.size
        wheels = [chunk.wheel_position] + [axle['wheel_position'] for axle in chunk.axles]
        self._samples.append((
            t, np.column_stack(wheels) if n else np.empty((0, len(wheels))), slot_map[rows],
            as_rows(chunk.rail_shear_force, n), as_rows(chunk.pad_force, n)))
        self._peaks.append(chunk_peaks(chunk, n))
        self._truth.append(tuple(record.every_wheel(name).copy()
                                 for name in ('wheel_position', 'contact_force',
                                              'flat_angle')) + (slot_map.copy(),))

    def _gathered(self):
        """Return the samples' and the truth's arrays over every chunk added."""
        w = self.n_slots
        empty = ((np.empty(0), np.empty((0, w)), np.empty((0, w), dtype=np.int64),
                  np.empty((0, self.site.bridge_x.size)), np.empty((0, self.site.cell_x.size))),
                 (np.empty((0, w)),) * 3 + (np.empty((0, w), dtype=np.int64),))
        samples = (tuple(np.concatenate(parts) for parts in zip(*self._samples))
                   if self._samples else empty[0])
        truth = (tuple(np.concatenate(parts) for parts in zip(*self._truth))
                 if self._truth else empty[1])
        return samples, truth

    def reports(self) -> TrainReport:
        """Return the report of the train: every wheel, front to back, and the summary."""
        (t, x, held, shear, cells), (x_full, force, angle, held_full) = self._gathered()
        peaks = joined_peaks(self._peaks)
        wheels = []
        for i, vehicle in enumerate(self.consist.vehicles):
            for a in range(AXLES_PER_CAR):
                j = AXLES_PER_CAR * i + a
                truth = dict(speed_mps=self.speed, static_load_n=float(self.loads[j]),
                             x_full=_of_wheel(x_full, held_full, j),
                             contact_force_full=_of_wheel(force, held_full, j),
                             flat_angle_full=_of_wheel(angle, held_full, j))
                report = wheel_report(j + 1, t, _of_wheel(x, held, j), shear, cells,
                                      self.site, self.thresholds, truth, *peaks)
                wheels.append(TrainWheelReport(i + 1, a + 1, vehicle.load,
                                               float(vehicle.axle_flat_lengths_mm[a]),
                                               report))
        return train_summary(self.train, wheels, len(self.consist.vehicles),
                             3.6 * self.speed)


def _of_wheel(values: np.ndarray, held: np.ndarray, wheel: int) -> np.ndarray:
    """Return train wheel ``wheel``'s column: from the slot holding it, NaN where none does."""
    out = np.full(values.shape[0], np.nan)
    rows, slots = np.nonzero(held == wheel)
    out[rows] = values[rows, slots]
    return out
