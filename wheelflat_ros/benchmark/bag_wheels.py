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

"""A train's bag as a detector reads it: the site's channels and where each wheel was.

A site's detector has its sensors' samples and, from its axle counters,
where each wheel is at each instant.  In a train's bag the site's topics
(``track/...``) run at the sample rate throughout; the wheel slots' topics
(``wheel/state``, ``axle_k/state``) give each slot's wheel position, and
``train/wheel_slots`` which wheel of the train each slot holds.
:func:`read_train_bag` joins them: for every train wheel (its axle in the
train) the site samples at which a slot held it, and the wheel's position
there.  Nothing of the ground truth is used but the positions (the axle
counters' job).
"""

from typing import Dict, NamedTuple, Sequence

import numpy as np

from ..bags import read
from ..topics.catalogue import rail_accel_topics


class TrainBag(NamedTuple):
    """The site's samples of one train and, per train wheel, where it was at which sample."""

    stamp_ns: np.ndarray             # (n,) the site's samples
    accel: np.ndarray                # (n, K) the rail accelerometers, m/s^2, gravity removed
    shear: np.ndarray                # (n, B) the shear bridges, N
    cells: np.ndarray                # (n, C) the load cells, N
    wheels: Dict[int, tuple]         # axle in train -> (sample rows (m,), positions (m,) m)


def _slot_topics(slots: int) -> list:
    return ['/wheel/state'] + [f'/axle_{k}/state' for k in range(2, slots + 1)]


def read_train_bag(bag_dir: str, accelerometers: int, slots: int = 12,
                   gravity_mps2: float = None) -> TrainBag:
    """Read a train's bag (``wheelflat-sim dataset``'s or ``record``'s) into a :class:`TrainBag`.

    ``accelerometers``: how many ``track/rail_accel_k`` topics the site has;
    ``slots``: the model's wheel slots (12 on the default section);
    ``gravity_mps2``: what the accelerometers read at rest (the schema's
    default if None).
    """
    if gravity_mps2 is None:
        from .. import schema
        gravity_mps2 = schema.defaults()['gravity_mps2']
    accel_topics = ['/' + t for t in rail_accel_topics(accelerometers)]
    state = _slot_topics(slots)
    data = read(bag_dir, topics=['/train/wheel_slots', '/track/shear_bridges',
                                 '/track/sleepers'] + state + accel_topics)
    site = data['/track/shear_bridges']
    stamps = np.asarray(site['stamp_ns'], dtype=np.int64)
    accel = (np.column_stack([np.asarray(data[t]['linear_acceleration'])[:, 2] - gravity_mps2
                              for t in accel_topics])
             if accel_topics else np.empty((stamps.size, 0)))
    labels = data['/train/wheel_slots']
    wheel_stamps = np.asarray(labels['stamp_ns'], dtype=np.int64)
    rows = np.searchsorted(stamps, wheel_stamps)
    if rows.size and (rows.max() >= stamps.size or not np.array_equal(stamps[rows],
                                                                      wheel_stamps)):
        raise ValueError(f'{bag_dir}: the wheel samples are not samples of the site')
    held = np.column_stack([np.asarray(labels[f'slot_{k}/axle_in_train'])
                            for k in range(1, slots + 1)]).astype(np.int64)
    position = np.column_stack([np.asarray(data[t]['wheel_position']) for t in state])
    wheels: Dict[int, tuple] = {}
    for axle in np.unique(held[held > 0]):
        sample, slot = np.nonzero(held == axle)
        order = np.argsort(sample, kind='stable')
        wheels[int(axle)] = (rows[sample[order]], position[sample[order], slot[order]])
    return TrainBag(stamps, accel, np.asarray(site['effort'], dtype=np.float64),
                    np.asarray(data['/track/sleepers']['effort'], dtype=np.float64), wheels)


def window_rows(positions: np.ndarray, rows: np.ndarray, centre_m: float,
                half_width_m: float) -> np.ndarray:
    """Return the sample rows at which the wheel was within ``half_width_m`` of ``centre_m``."""
    return rows[np.abs(positions - centre_m) <= half_width_m]


def wheel_windows(bag: TrainBag, axles: Sequence[int], accelerometer: int, centre_m: float,
                  half_width_m: float) -> Dict[int, np.ndarray]:
    """Return accelerometer ``accelerometer``'s samples (0-based) while each wheel passed it."""
    out = {}
    for axle in axles:
        rows, positions = bag.wheels.get(int(axle), (np.empty(0, np.int64), np.empty(0)))
        out[int(axle)] = bag.accel[window_rows(positions, rows, centre_m, half_width_m),
                                   accelerometer]
    return out
