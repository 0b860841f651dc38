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

"""What the solver records at every time step: the virtual sensors.

The step kernel writes one row of a float64 array per time step; the columns
are laid out by :func:`channel_layout`.  :class:`Record` gives the rows named
views.  Units are SI; forces are compression positive; vertical displacements,
velocities and accelerations are positive upwards.
"""

from typing import Dict, NamedTuple

import numpy as np

#: (name, width, unit, meaning); width 'S' means one column per sleeper and
#: 'V' one column per vehicle mass (m_bg1..m_bg4).
CHANNELS = (
    ('t', 1, 's', 'simulated time at the end of the step'),
    ('contact_force', 1, 'N', 'normal wheel-rail contact force (compression positive)'),
    ('friction_force', 1, 'N', 'longitudinal friction force on the wheel (Eq. 65)'),
    ('friction_torque', 1, 'N m', 'friction torque about the axle (Eq. 66)'),
    ('max_penetration', 1, 'm', 'largest penetration over the contact window; <= 0 '
     'means no contact'),
    ('contact_length', 1, 'm', 'length of the window where the penetration is positive'),
    ('wheel_position', 1, 'm', 'x of the wheel centre along the track'),
    ('flat_angle', 1, 'rad', 'rotation still needed to bring the flat centre onto the '
     'rail, in [0, 2 pi)'),
    ('rail_displacement_at_contact', 1, 'm', 'rail displacement under the wheel centre'),
    ('newton_iterations', 1, '', 'Newton-Raphson iterations of the step'),
    ('vehicle_displacement', 'V', 'm', 'displacement of m_bg1..m_bg4 from the unloaded '
     'state'),
    ('vehicle_velocity', 'V', 'm/s', 'velocity of m_bg1..m_bg4'),
    ('vehicle_acceleration', 'V', 'm/s^2', 'acceleration of m_bg1..m_bg4 (m_bg2 is the '
     'axlebox)'),
    ('pad_force', 'S', 'N', 'rail-pad force at each sleeper (compression positive)'),
    ('sleeper_displacement', 'S', 'm', 'displacement of each sleeper'),
    ('sleeper_velocity', 'S', 'm/s', 'velocity of each sleeper'),
)

N_VEHICLE = 4


def channel_layout(n_sleepers: int) -> Dict[str, slice]:
    """Column slice of each channel in a record row."""
    layout = {}
    col = 0
    for name, width, _, _ in CHANNELS:
        w = n_sleepers if width == 'S' else N_VEHICLE if width == 'V' else width
        layout[name] = slice(col, col + w)
        col += w
    return layout


def n_columns(n_sleepers: int) -> int:
    """Width of one record row."""
    return 10 + 3 * N_VEHICLE + 3 * n_sleepers


class Record(NamedTuple):
    """Named views on record rows (each field has one row per time step)."""

    t: np.ndarray
    contact_force: np.ndarray
    friction_force: np.ndarray
    friction_torque: np.ndarray
    max_penetration: np.ndarray
    contact_length: np.ndarray
    wheel_position: np.ndarray
    flat_angle: np.ndarray
    rail_displacement_at_contact: np.ndarray
    newton_iterations: np.ndarray
    vehicle_displacement: np.ndarray   # (n, 4)
    vehicle_velocity: np.ndarray       # (n, 4)
    vehicle_acceleration: np.ndarray   # (n, 4)
    pad_force: np.ndarray              # (n, n_sleepers)
    sleeper_displacement: np.ndarray   # (n, n_sleepers)
    sleeper_velocity: np.ndarray       # (n, n_sleepers)

    @classmethod
    def from_rows(cls, rows: np.ndarray, n_sleepers: int) -> 'Record':
        """Wrap a (n_steps, n_columns) array; scalar channels become 1-D views."""
        layout = channel_layout(n_sleepers)
        fields = {}
        for name, width, _, _ in CHANNELS:
            view = rows[:, layout[name]]
            fields[name] = view[:, 0] if width == 1 else view
        return cls(**fields)

    @property
    def n_samples(self) -> int:
        """Return the number of time steps held."""
        return self.t.shape[0]

    @property
    def axlebox_acceleration(self) -> np.ndarray:
        """Vertical acceleration of m_bg2, the axlebox [m/s^2]."""
        return self.vehicle_acceleration[:, 1]

    @staticmethod
    def concatenate(records) -> 'Record':
        """Join consecutive records along time."""
        records = list(records)
        return Record(*[np.concatenate([getattr(r, f) for r in records])
                        for f in Record._fields])
