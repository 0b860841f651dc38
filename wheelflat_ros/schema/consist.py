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

"""A train file: a consist of vehicles front to back, read once and checked.

The file is YAML::

    vehicle_types:            # optional: a type's data, each key optional
      wagon: {length_over_couplers_m: 13.92}
    vehicles:                 # front to back
      - {type: wagon, count: 2, load: loaded, axle_flat_lengths_mm: [0, 0, 0, 0]}
      - {type: wagon, load: empty, axle_flat_lengths_mm: [0, 80, 0, 0],
         axle_flat_angles_deg: [0, 90, 0, 0], flat_shape: [chord, rounded, chord, chord]}

:func:`read_consist` returns an immutable :class:`Consist`: each vehicle
with its axles' distances behind the train's front, its car-body mass and
its wheels' flats.  A file that cannot be used raises a one-line
ParameterError naming the file, the line (YAML's marks) and what is
allowed; it never quotes the file's values.

Only the four-axle wagon of ``vehicle_model: wagon`` is a type so far.  Its
data (each source a manufacturer's data sheet of the 1520 mm gondola cars
12-132, 12-1303, 12-2104 and 12-296-01, which agree): 13 920 mm over the
couplers' pulling faces, bogie centres 8 650 mm apart, 18-100 / 18-9771
bogies of 1 850 mm wheelbase, tare 23.5 t (24 t for the 12-132).  The
spacings default to the parameter set's ``bogie_centre_distance_m`` and
``bogie_wheelbase_m``; a loaded wagon's car body is ``car_body_mass_kg``
(the paper's), an empty one's is the tare less the running gear of the
model, ``tare_mass_kg / 8 - (m_bg1 + m_bg2 + m_bg3)`` per wheel.  No
locomotive: no cited data for a six-axle 1520 mm locomotive's axle layout
was at hand, and the model has no six-axle vehicle.
"""

from dataclasses import dataclass
from typing import Any, Dict, List, Mapping, Optional, Tuple

import yaml

from .table import BY_NAME, defaults
from .values import WAGON_LENGTH_M
from .yaml_nodes import Entries, MAX_FILE_BYTES, scalar, Source

#: The largest train file read [bytes], and the most vehicles after ``count``.
MAX_TRAIN_FILE_BYTES = MAX_FILE_BYTES
MAX_VEHICLES = 400

#: The wagon's tare, whole vehicle [kg] (data sheets of 12-1303, 12-2104, 12-296-01).
WAGON_TARE_MASS_KG = 23500.0

TYPES = ('wagon',)
LOADS = ('loaded', 'empty')
AXLES_PER_VEHICLE = 4
TOP_KEYS = ('vehicles', 'vehicle_types')
VEHICLE_KEYS = ('type', 'count', 'load', 'car_body_mass_kg', 'axle_flat_lengths_mm',
                'axle_flat_angles_deg', 'flat_shape')
TYPE_KEYS = ('length_over_couplers_m', 'bogie_centre_distance_m', 'bogie_wheelbase_m',
             'tare_mass_kg')
_WHERE = "parameter 'train_file'"
#: What a train file holds, as the errors of a file not YAML, or empty, say.
EXPECTED = ('a vehicles: list', "a 'vehicles:' list, front to back")


@dataclass(frozen=True)
class VehicleType:
    """A vehicle type's geometry and tare; axles symmetric about the middle."""

    name: str
    length_over_couplers_m: float
    bogie_centre_distance_m: float
    bogie_wheelbase_m: float
    tare_mass_kg: float

    @property
    def overhang_m(self) -> float:
        """Distance from the front coupler face to axle 1 [m]."""
        return 0.5 * (self.length_over_couplers_m - self.bogie_centre_distance_m
                      - self.bogie_wheelbase_m)

    @property
    def axle_offsets_m(self) -> Tuple[float, ...]:
        """Each axle's distance behind the vehicle's front coupler face [m]."""
        o, a, b = self.overhang_m, self.bogie_wheelbase_m, self.bogie_centre_distance_m
        return (o, o + a, o + b, o + a + b)


@dataclass(frozen=True)
class Vehicle:
    """One vehicle of a consist, after ``count`` is expanded."""

    index: int                              # 0 the front vehicle
    type: str
    line: int                               # the file's line of its entry
    front_m: float                          # its front coupler face behind the train's front
    axle_positions_m: Tuple[float, ...]     # behind the train's front, axle 1 first
    load: str                               # 'loaded', 'empty' or 'mass' (car_body_mass_kg)
    car_body_mass_kg: float                 # an eighth of the car body, as car_body_mass_kg
    mass_kg: float                          # the whole vehicle (both rails)
    axle_flat_lengths_mm: Tuple[float, ...]
    axle_flat_angles_deg: Optional[Tuple[float, ...]]   # None: the parameter set's
    flat_shapes: Optional[Tuple[str, ...]]              # None: flat_shape of the set


@dataclass(frozen=True)
class Consist:
    """A train front to back: its vehicles, their types, its length."""

    path: str
    vehicles: Tuple[Vehicle, ...]
    types: Tuple[VehicleType, ...]

    @property
    def length_m(self) -> float:
        """Length over the couplers of the whole train [m]."""
        last = self.vehicles[-1]
        return last.front_m + self.type_of(last).length_over_couplers_m

    @property
    def axle_positions_m(self) -> Tuple[float, ...]:
        """Every axle's distance behind the train's front, front to back [m]."""
        return tuple(x for v in self.vehicles for x in v.axle_positions_m)

    @property
    def axle_count(self) -> int:
        """Return the number of axles of the train."""
        return sum(len(v.axle_positions_m) for v in self.vehicles)

    @property
    def mass_kg(self) -> float:
        """Mass of the whole train [kg]."""
        return sum(v.mass_kg for v in self.vehicles)

    def type_of(self, vehicle: Vehicle) -> VehicleType:
        """Return the VehicleType of ``vehicle``."""
        return next(t for t in self.types if t.name == vehicle.type)


def read_consist(path: str, params: Optional[Mapping[str, Any]] = None) -> Consist:
    """Read and check a train file; ``params`` a resolved set (the schema's defaults if None).

    Raises a one-line ParameterError naming the file, the line and what is
    allowed for anything it cannot use.
    """
    values = defaults('wagon') if params is None else params
    src = Source(_WHERE, path)
    return consist_from_node(src.compose(*EXPECTED), src, values)


def consist_from_node(root: yaml.Node, src: Source, values: Mapping[str, Any]) -> Consist:
    """Return the consist of a train file's top node (a mapping of vehicles, vehicle_types)."""
    return consist_from_entries(src.mapping(root, 'the file', TOP_KEYS), root, src, values)


def consist_from_entries(top: Entries, node: yaml.Node, src: Source,
                         values: Mapping[str, Any]) -> Consist:
    """Return the consist of a mapping's vehicles and vehicle_types entries.

    ``top`` holds the entries already checked by :meth:`Source.mapping`
    (other keys of the mapping are ignored); ``node`` is the mapping, whose
    line a missing ``vehicles:`` names.  The consist's path is ``src.path``.
    """
    if 'vehicles' not in top:
        raise src.bad(node, "no 'vehicles:' list (the vehicles front to back)")
    types = _types(top.get('vehicle_types'), src, values)
    entries = top['vehicles'][1]
    if not isinstance(entries, yaml.SequenceNode) or not entries.value:
        raise src.bad(entries, "'vehicles' must be a non-empty list of vehicles, "
                      'front to back')
    running = (values['contact_mass_kg'] + values['wheelset_mass_kg']
               + values['bogie_mass_kg'])
    vehicles: List[Vehicle] = []
    front = 0.0
    for entry in entries.value:
        fields = _vehicle(entry, src, types, values, running)
        vtype = types[fields['type']]
        for _ in range(fields.pop('count')):
            if len(vehicles) == MAX_VEHICLES:
                raise src.bad(entry, f'more than {MAX_VEHICLES} vehicles in the train')
            axles = tuple(front + x for x in vtype.axle_offsets_m)
            vehicles.append(Vehicle(index=len(vehicles), front_m=front,
                                    axle_positions_m=axles, **fields))
            front += vtype.length_over_couplers_m
    used = sorted({v.type for v in vehicles})
    return Consist(src.path, tuple(vehicles), tuple(types[name] for name in used))


def _per_wheel(node: yaml.Node, src: Source, key: str, item) -> Tuple[Any, ...]:
    """Return a list of one entry per axle, each checked by ``item(node)``."""
    if not isinstance(node, yaml.SequenceNode) or len(node.value) != AXLES_PER_VEHICLE:
        got = (f'{len(node.value)} entries' if isinstance(node, yaml.SequenceNode)
               else 'not a list')
        raise src.bad(node, f'{key}: allowed a list of {AXLES_PER_VEHICLE} entries, '
                      f'axle 1 (leading) first; {got} here')
    return tuple(item(n) for n in node.value)


# -- types and vehicles -------------------------------------------------------

def _types(node: Optional[Tuple[yaml.Node, yaml.Node]], src: Source,
           values: Mapping[str, Any]) -> Dict[str, VehicleType]:
    """Return the vehicle types: the defaults, with what the file's vehicle_types changes."""
    data = {'wagon': {'length_over_couplers_m': WAGON_LENGTH_M,
                      'bogie_centre_distance_m': values['bogie_centre_distance_m'],
                      'bogie_wheelbase_m': values['bogie_wheelbase_m'],
                      'tare_mass_kg': WAGON_TARE_MASS_KG}}
    if node is not None:
        for name, (key_node, body) in src.mapping(node[1], 'vehicle_types', TYPES).items():
            for key, (_, value) in src.mapping(body, f'vehicle type {name}',
                                               TYPE_KEYS).items():
                data[name][key] = src.number(value, key, 0.0, 1e6, exclusive_lo=True)
            _check_type(data[name], src, key_node, name)
    for name in data:
        _check_type(data[name], src, 1, name)
    return {name: VehicleType(name, **fields) for name, fields in data.items()}


def _check_type(fields: Mapping[str, float], src: Source, where: Any, name: str) -> None:
    """Raise unless the bogies and their axles fit inside the vehicle's length."""
    if fields['length_over_couplers_m'] < (fields['bogie_centre_distance_m']
                                           + fields['bogie_wheelbase_m']):
        raise src.bad(where, f'vehicle type {name}: length_over_couplers_m must be at '
                      'least bogie_centre_distance_m + bogie_wheelbase_m (the axles inside '
                      'the couplers)')
    if fields['bogie_centre_distance_m'] < fields['bogie_wheelbase_m']:
        raise src.bad(where, f'vehicle type {name}: bogie_centre_distance_m must be at '
                      'least bogie_wheelbase_m (the bogies apart)')


def _vehicle(node: yaml.Node, src: Source, types: Mapping[str, VehicleType],
             values: Mapping[str, Any], running: float) -> Dict[str, Any]:
    """Return the fields of one vehicles: entry (with its ``count``), checked."""
    entry = src.mapping(node, 'a vehicle', VEHICLE_KEYS)
    if 'type' not in entry:
        raise src.bad(node, f"a vehicle needs a type: ({', '.join(TYPES)})")
    kind = scalar(entry['type'][1])
    if kind not in TYPES:
        extra = ('; a locomotive is not modelled yet' if kind == 'locomotive' else '')
        raise src.bad(entry['type'][1], f"type: allowed {', '.join(TYPES)}{extra}")
    if 'axle_flat_lengths_mm' not in entry:
        raise src.bad(node, 'a vehicle needs axle_flat_lengths_mm (one flat length '
                      'per axle, 0 for a round wheel)')
    count = 1
    if 'count' in entry:
        count = src.number(entry['count'][1], 'count', 1, MAX_VEHICLES, integer=True)
    mass, load = _car_body(entry, src, types[kind], values, running)
    lengths_p, angles_p = BY_NAME['axle_flat_lengths_mm'], BY_NAME['axle_flat_angles_deg']
    lengths = _per_wheel(entry['axle_flat_lengths_mm'][1], src, 'axle_flat_lengths_mm',
                         lambda n: src.number(n, 'axle_flat_lengths_mm',
                                              lengths_p.min, lengths_p.max))
    angles = shapes = None
    if 'axle_flat_angles_deg' in entry:
        angles = _per_wheel(entry['axle_flat_angles_deg'][1], src, 'axle_flat_angles_deg',
                            lambda n: src.number(n, 'axle_flat_angles_deg',
                                                 angles_p.min, angles_p.max))
    if 'flat_shape' in entry:
        shapes = _shapes(entry['flat_shape'][1], src)
    return dict(type=kind, line=node.start_mark.line + 1, count=count, load=load,
                car_body_mass_kg=mass, mass_kg=8.0 * (running + mass),
                axle_flat_lengths_mm=lengths, axle_flat_angles_deg=angles,
                flat_shapes=shapes)


def _car_body(entry, src: Source, vtype: VehicleType, values: Mapping[str, Any],
              running: float) -> Tuple[float, str]:
    """Return the car body's eighth [kg] and the load's name: loaded, empty or mass."""
    if 'load' in entry and 'car_body_mass_kg' in entry:
        raise src.bad(entry['car_body_mass_kg'][0], 'give load or car_body_mass_kg, '
                      'not both')
    if 'car_body_mass_kg' in entry:
        p = BY_NAME['car_body_mass_kg']
        return src.number(entry['car_body_mass_kg'][1], 'car_body_mass_kg', p.min,
                          p.max, exclusive_lo=True), 'mass'
    load = 'loaded'
    if 'load' in entry:
        load = scalar(entry['load'][1])
        if load not in LOADS:
            raise src.bad(entry['load'][1], f"load: allowed {', '.join(LOADS)} (or "
                          'car_body_mass_kg instead)')
    if load == 'loaded':
        return float(values['car_body_mass_kg']), load
    mass = vtype.tare_mass_kg / 8.0 - running
    if mass <= 0.0:
        raise src.bad(entry['load'][1], f'load: empty: the tare of {vtype.name} '
                      f'({vtype.tare_mass_kg:g} kg) is not more than its running gear '
                      '(8 (contact_mass_kg + wheelset_mass_kg + bogie_mass_kg))')
    return mass, load


def _shapes(node: yaml.Node, src: Source) -> Tuple[str, ...]:
    """Return the flat shape of each wheel: one name for all, or a list of four."""
    choices = BY_NAME['flat_shape'].choices
    allowed = (f"flat_shape: allowed one of {', '.join(choices)}, or a list of "
               f'{AXLES_PER_VEHICLE} of them (axle 1 first)')

    def one(n):
        value = scalar(n)
        if value not in choices:
            raise src.bad(n, allowed)
        return value
    if isinstance(node, yaml.ScalarNode):
        return (one(node),) * AXLES_PER_VEHICLE
    if not isinstance(node, yaml.SequenceNode):
        raise src.bad(node, allowed)
    return _per_wheel(node, src, 'flat_shape', one)
