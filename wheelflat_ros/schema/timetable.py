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

"""A timetable: the trains a wayside site sees, one after another, cycled forever.

The file is YAML::

    seed: 7                     # optional, an integer >= 0 (default 0): seeds every random part
    trains:                     # played in order, then again from the first (a cycle)
      - consist: ../trains/mixed_freight.yaml   # a train file, relative to this file's folder
        speed_kmh: 80           # [1, 300], as the parameter speed_kmh
        headway_s: 120          # [0, 86400]: this train's last axle out to the next one's first in
        speed_jitter_kmh: 5     # optional (0): the speed uniform in speed_kmh +- this, each cycle
        flat_angles: random     # optional (random): each wheel's angle uniform in [0, 360) deg,
                                # each cycle; file: the consist's axle_flat_angles_deg
        random_flats:           # optional: besides the consist's own flats, each cycle,
          probability: 0.01     #   each round wheel is flatted with this chance, [0, 1],
          length_mm: [30, 80]   #   a flat of a length uniform in [lo, hi], each in [0, 400]
      - vehicles:               # or the train inline: vehicles (and vehicle_types) exactly
          - {type: wagon, count: 3, axle_flat_lengths_mm: [0, 0, 0, 0]}   # as in a train file
        speed_kmh: 60
        headway_s: 60

:func:`read_timetable` returns an immutable :class:`Timetable`; a file it
cannot use raises a one-line ParameterError naming the file, the line and
what is allowed, never quoting the file's values (a train file's own error
follows the timetable's file and line, and names the train file and its
line).  A train file used by several trains is read once.

Train ``k`` of the day (:meth:`Timetable.train`, k = 0, 1, 2, ...) is entry
``k % n`` of cycle ``k // n`` (``n`` entries).  Every random part of it comes
from ``numpy.random.default_rng(numpy.random.SeedSequence([seed, cycle,
entry_index]))``, which draws, in this order and always all of them,
whatever the entry asks for:

1. one uniform ``u`` for the speed: ``speed_kmh + speed_jitter_kmh (2u - 1)``,
   clipped to [1, 300];
2. two uniforms per wheel, front to back (vehicle by vehicle, axle 1 first):
   its chance ``c`` and its length ``l``; a wheel round in the consist gets a
   flat of ``lo + (hi - lo) l`` if ``c < probability`` (a wheel with a flat of
   its own keeps it; the shape is the vehicle's flat_shape, or the parameter
   set's);
3. one uniform ``a`` per wheel, front to back: its flat angle ``360 a`` deg
   (with ``flat_angles: random``).

So a train is the same wherever and whenever it is computed (a worker
process, a thread, another machine), and does not depend on the trains
computed before it.
"""

from dataclasses import dataclass, replace
import math
import operator
import os
from typing import Any, Dict, Mapping, Optional, Tuple

import numpy as np
import yaml

from .consist import (AXLES_PER_VEHICLE, Consist, consist_from_entries, consist_from_node,
                      EXPECTED as CONSIST_EXPECTED, read_consist, TOP_KEYS as CONSIST_KEYS)
from .parameter import ParameterError
from .table import BY_NAME, defaults
from .values import axle_flat_angles_deg, WAGON_LENGTH_M, wagon_slots
from .yaml_nodes import Entries, MAX_FILE_BYTES, scalar, Source

#: The largest timetable read [bytes], and the most trains in it.
MAX_TIMETABLE_BYTES = MAX_FILE_BYTES
MAX_TRAINS = 1000
#: The longest headway [s]: a day.
MAX_HEADWAY_S = 86400.0

FLAT_ANGLES = ('random', 'file')
TOP_KEYS = ('seed', 'trains')
ENTRY_KEYS = ('consist', 'vehicles', 'vehicle_types', 'speed_kmh', 'headway_s',
              'speed_jitter_kmh', 'flat_angles', 'random_flats')
RANDOM_FLAT_KEYS = ('probability', 'length_mm')
_WHERE = "parameter 'timetable_file'"
_EXPECTED = ('a trains: list', "a 'trains:' list, the trains in order")
_SPEED = BY_NAME['speed_kmh']
_SEED = BY_NAME['random_seed']
_FLAT_LENGTH = BY_NAME['flat_length_mm']
_WHEELS = AXLES_PER_VEHICLE


def _fallback_angles(values: Mapping[str, Any]) -> Tuple[float, ...]:
    """Return the parameter set's flat angle of each wheel of a vehicle, axle 1 first [deg].

    A set of the one-wheel model (vehicle_model quarter) gives its one
    angle to every wheel.
    """
    angles = [float(a) for a in axle_flat_angles_deg(values)]
    return tuple(angles) if len(angles) == _WHEELS else (angles[0],) * _WHEELS


_DEFAULT_ANGLES = _fallback_angles(defaults('wagon'))


@dataclass(frozen=True)
class TimetableEntry:
    """One train of the timetable, as the file gives it (its random parts not drawn)."""

    consist: Consist
    speed_kmh: float
    headway_s: float                     # its last axle out to the next train's first axle in
    speed_jitter_kmh: float = 0.0
    flat_angles: str = 'random'          # 'random' or 'file'
    random_flat_probability: float = 0.0
    random_flat_length_mm: Optional[Tuple[float, float]] = None   # (lo, hi); None: none
    line: int = 0                        # the file's line of its entry (0: not from a file)


@dataclass(frozen=True)
class ScheduledTrain:
    """Train ``number`` of the day: an entry with its random parts drawn."""

    number: int                          # k: 0 the first train of the day
    cycle: int                           # k // len(entries)
    entry_index: int                     # k % len(entries)
    consist: Consist                     # the entry's, with the random flats
    speed_kmh: float
    headway_s: float
    flat_angles_deg: Tuple[float, ...]   # one per axle, front to back
    flatted_axles: Tuple[Tuple[int, int], ...]   # (vehicle index, axle 0..3) of each flat


@dataclass(frozen=True)
class Timetable:
    """The trains of a day in order, played again from the first when they are done."""

    path: str
    seed: int
    entries: Tuple[TimetableEntry, ...]
    #: Each wheel's angle, axle 1 first, of a vehicle that gives none (flat_angles file).
    default_flat_angles_deg: Tuple[float, ...] = _DEFAULT_ANGLES

    def __post_init__(self):
        """Refuse a timetable without trains."""
        if not self.entries:
            raise ValueError('a timetable needs at least one train')

    @classmethod
    def from_consist(cls, consist: Consist, speed_kmh: float, headway_s: float,
                     seed: int = 0,
                     params: Optional[Mapping[str, Any]] = None) -> 'Timetable':
        """Return the timetable of one train file: one entry, its angles the file's.

        ``params`` gives the angles of the vehicles that give none (the
        schema's defaults if None).  Raises ParameterError for a value out
        of the range a timetable file allows.
        """
        speed = _argument('speed_kmh', speed_kmh, _SPEED.min, _SPEED.max)
        headway = _argument('headway_s', headway_s, 0.0, MAX_HEADWAY_S)
        seed = int(_argument('seed', seed, _SEED.min, _SEED.max, integer=True))
        angles = _DEFAULT_ANGLES if params is None else _fallback_angles(params)
        entry = TimetableEntry(consist, speed, headway, flat_angles='file')
        return cls(consist.path, seed, (entry,), angles)

    def train(self, k: int) -> ScheduledTrain:
        """Return train ``k`` of the day (0 the first), its random parts drawn.

        The draws are those of the module's docstring, from the generator
        of (seed, cycle, entry index) alone.
        """
        if isinstance(k, bool):
            raise TypeError('a train number is an integer, not a bool')
        k = operator.index(k)
        if k < 0:
            raise ValueError('a train number is at least 0')
        cycle, index = divmod(k, len(self.entries))
        entry = self.entries[index]
        rng = np.random.default_rng(np.random.SeedSequence([self.seed, cycle, index]))
        wheels = entry.consist.axle_count
        speed_u = rng.random()
        flat_u = rng.random((wheels, 2))
        angle_u = rng.random(wheels)
        speed = entry.speed_kmh + entry.speed_jitter_kmh * (2.0 * speed_u - 1.0)
        speed = min(max(speed, _SPEED.min), _SPEED.max)
        consist = _with_random_flats(entry, flat_u)
        if entry.flat_angles == 'random':
            angles = tuple(float(360.0 * a) for a in angle_u)
        else:
            angles = tuple(float(a) for v in consist.vehicles
                           for a in (v.axle_flat_angles_deg or self.default_flat_angles_deg))
        flatted = tuple((v.index, axle) for v in consist.vehicles
                        for axle, length in enumerate(v.axle_flat_lengths_mm) if length > 0.0)
        return ScheduledTrain(number=k, cycle=cycle, entry_index=index, consist=consist,
                              speed_kmh=float(speed), headway_s=entry.headway_s,
                              flat_angles_deg=angles, flatted_axles=flatted)


def _with_random_flats(entry: TimetableEntry, flat_u: np.ndarray) -> Consist:
    """Return the entry's consist with the random flats of ``flat_u`` (chance, length a wheel)."""
    if entry.random_flat_length_mm is None or entry.random_flat_probability <= 0.0:
        return entry.consist
    lo, hi = entry.random_flat_length_mm
    vehicles = []
    wheel = 0
    for vehicle in entry.consist.vehicles:
        lengths = list(vehicle.axle_flat_lengths_mm)
        for axle, own in enumerate(lengths):
            chance, length = flat_u[wheel]
            wheel += 1
            if own == 0.0 and chance < entry.random_flat_probability:
                lengths[axle] = float(lo + (hi - lo) * length)
        vehicles.append(replace(vehicle, axle_flat_lengths_mm=tuple(lengths)))
    return replace(entry.consist, vehicles=tuple(vehicles))


def _argument(name: str, value: Any, lo: float, hi: float, integer: bool = False) -> float:
    """Return a number argument in [lo, hi], or raise ParameterError naming it and the range."""
    kind = 'an integer' if integer else 'a finite number'
    ok = (not isinstance(value, bool) and isinstance(value, (int, float, np.number))
          and math.isfinite(value) and lo <= value <= hi
          and (not integer or float(value).is_integer()))
    if not ok:
        raise ParameterError(f'Timetable.from_consist: {name}: allowed {kind} in '
                             f'[{lo:g}, {hi:g}]')
    return float(value)


# -- the file -------------------------------------------------------------------

def read_timetable(path: str, params: Optional[Mapping[str, Any]] = None) -> Timetable:
    """Read and check a timetable and its train files; ``params`` a resolved set.

    ``params`` (the schema's defaults if None) is what the train files are
    read with (read_consist's), and gives the flat angles of the vehicles
    that give none.  Raises a one-line ParameterError naming the file, the
    line and what is allowed for anything it cannot use.
    """
    values = defaults('wagon') if params is None else params
    src = Source(_WHERE, path)
    root = src.compose(*_EXPECTED, max_bytes=MAX_TIMETABLE_BYTES)
    top = src.mapping(root, 'the file', TOP_KEYS)
    seed = 0
    if 'seed' in top:
        seed = src.number(top['seed'][1], 'seed', _SEED.min, _SEED.max, integer=True)
    if 'trains' not in top:
        raise src.bad(root, "no 'trains:' list (the trains in order)")
    trains = top['trains'][1]
    if not isinstance(trains, yaml.SequenceNode) or not trains.value:
        raise src.bad(trains, "'trains' must be a non-empty list of trains, in order")
    if len(trains.value) > MAX_TRAINS:
        raise src.bad(trains.value[MAX_TRAINS], f'more than {MAX_TRAINS} trains')
    files: Dict[str, Consist] = {}
    entries = tuple(_entry(node, src, values, files) for node in trains.value)
    return Timetable(path, seed, entries, _fallback_angles(values))


def _entry(node: yaml.Node, src: Source, values: Mapping[str, Any],
           files: Dict[str, Consist]) -> TimetableEntry:
    """Return one trains: entry, checked."""
    entry = src.mapping(node, 'a train', ENTRY_KEYS)
    consist = _consist(entry, node, src, values, files)
    for key, what in (('speed_kmh', 'its speed'),
                      ('headway_s', "the time from its last axle out to the next train's "
                       'first axle in')):
        if key not in entry:
            raise src.bad(node, f'a train needs {key} ({what})')
    speed = src.number(entry['speed_kmh'][1], 'speed_kmh', _SPEED.min, _SPEED.max)
    headway = src.number(entry['headway_s'][1], 'headway_s', 0.0, MAX_HEADWAY_S)
    jitter = 0.0
    if 'speed_jitter_kmh' in entry:
        jitter = src.number(entry['speed_jitter_kmh'][1], 'speed_jitter_kmh', 0.0,
                            _SPEED.max - _SPEED.min)
    angles = 'random'
    if 'flat_angles' in entry:
        angles = src.choice(entry['flat_angles'][1], 'flat_angles', FLAT_ANGLES)
    probability, lengths = 0.0, None
    if 'random_flats' in entry:
        probability, lengths = _random_flats(entry['random_flats'][1], src)
    return TimetableEntry(consist, speed, headway, jitter, angles, probability, lengths,
                          line=node.start_mark.line + 1)


def _consist(entry: Entries, node: yaml.Node, src: Source, values: Mapping[str, Any],
             files: Dict[str, Consist]) -> Consist:
    """Return a train's consist: its train file's (read once), or its inline vehicles."""
    if 'consist' in entry and 'vehicles' in entry:
        raise src.bad(entry['vehicles'][0], 'a train: give consist (a train file) or '
                      'vehicles (the train inline), not both')
    if 'consist' not in entry:
        if 'vehicles' not in entry:
            raise src.bad(node, 'a train needs consist: (a train file) or vehicles: (the '
                          'train inline, as in a train file)')
        inline = {key: entry[key] for key in CONSIST_KEYS if key in entry}
        return consist_from_entries(inline, node, src, values)
    if 'vehicle_types' in entry:
        raise src.bad(entry['vehicle_types'][0], 'a train: vehicle_types only with '
                      'vehicles (inline), not with consist (a train file has its own)')
    value_node = entry['consist'][1]
    name = scalar(value_node)
    if not isinstance(name, str) or not name.strip():
        raise src.bad(value_node, "consist: allowed the path of a train file, relative "
                      "to this file's folder, or absolute")
    target = os.path.join(os.path.dirname(src.path), name)
    if target not in files:
        line = value_node.start_mark.line + 1
        inner = Source(f'{src.where}: file {src.path!r} line {line}: consist', target)
        files[target] = consist_from_node(inner.compose(*CONSIST_EXPECTED), inner, values)
    return files[target]


def _random_flats(node: yaml.Node, src: Source) -> Tuple[float, Tuple[float, float]]:
    """Return random_flats' probability and its (lo, hi) flat lengths [mm], checked."""
    what = 'random_flats'
    entry = src.mapping(node, what, RANDOM_FLAT_KEYS)
    for key, meaning in (('probability', "each wheel's chance, in [0, 1]"),
                         ('length_mm', 'the range [lo, hi] of the flat lengths')):
        if key not in entry:
            raise src.bad(node, f'{what} needs {key} ({meaning})')
    probability = src.number(entry['probability'][1], f'{what}: probability', 0.0, 1.0)
    span = entry['length_mm'][1]
    key = f'{what}: length_mm'
    allowed = (f'{key}: allowed a list [lo, hi] of two flat lengths in '
               f'[{_FLAT_LENGTH.min:g}, {_FLAT_LENGTH.max:g}] mm, lo <= hi')
    if not isinstance(span, yaml.SequenceNode) or len(span.value) != 2:
        raise src.bad(span, allowed)
    lo, hi = (src.number(n, key, _FLAT_LENGTH.min, _FLAT_LENGTH.max) for n in span.value)
    if lo > hi:
        raise src.bad(span, f'{allowed}; lo > hi here')
    return probability, (lo, hi)


def traffic_of(values: Mapping[str, Any]) -> Timetable:
    """Return the trains of a resolved set under vehicle_model train, read once.

    ``timetable_file`` as it is, or ``train_file`` run again and again at
    ``speed_kmh``, ``train_headway_s`` apart, its angles the file's.  Every
    train's wagons must fit the section's slots as the default wagon does
    (``wagon_slots``): a shorter wagon type would need more.  Raises a
    one-line ParameterError.
    """
    if values['timetable_file']:
        timetable = read_timetable(values['timetable_file'], values)
    else:
        consist = read_consist(values['train_file'], values)
        timetable = Timetable.from_consist(consist, values['speed_kmh'],
                                           values['train_headway_s'], params=values)
    slots = wagon_slots(values)
    for entry in timetable.entries:
        for vtype in entry.consist.types:
            spread = vtype.axle_offsets_m[-1] - vtype.axle_offsets_m[0]
            need = wagon_slots(values, vtype.length_over_couplers_m, spread)
            if need > slots:
                raise ParameterError(
                    f'{entry.consist.path}: vehicle type {vtype.name} '
                    f'({vtype.length_over_couplers_m:g} m) needs {need} wagon slots on the '
                    f'section, allowed types that need at most {slots} (as the '
                    f'{WAGON_LENGTH_M:g} m wagon)')
    return timetable
