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

"""What the detector benchmark's trains are drawn from: the presets and the draws.

A :class:`Preset` names the distributions; :func:`draw_train` draws train
``i`` of a dataset of seed ``s`` from the generator of (s, i) alone, so a
dataset of more trains begins with the trains of a smaller one and a
rerun draws the same trains.  Per train (docs/BENCHMARK.md, "The dataset"):

* the consist: ``wagons`` four-axle wagons, each loaded with
  ``loaded_probability`` (else empty);
* the flats: each wheel flatted with ``flat_probability``, its length
  uniform in ``flat_length_mm``; the train's flats all of one shape, chord
  or rounded with equal odds (a rounded flat's depth is a parameter of the
  whole train: all its rounded flats share the first one's length and
  have the depth of that length's chord, a worn flat whose corners have
  rounded off); each wheel's flat angle uniform in [0, 360) deg;
* the speed, uniform in ``speed_kmh``;
* the track: one of :data:`TRACK_CLASSES` with equal odds, a spectrum's
  random phases and the dipped weld's depth drawn too;
* the sensors: ``sensor_model: daq`` with a drawn ``sensor_seed``, the
  sample rate one of ``sample_rates_hz``, and the train's place on the
  sample grid (its sample phase) uniform, by a first-train delay of up to
  one sample interval; a rail accelerometer on the rail foot over each
  instrumented sleeper (:data:`ACCELEROMETER_SLEEPERS`), so that a
  detector may use one or all of them;
* the split: ``test`` with ``test_fraction``, else ``train``, by train.
"""

import math
from dataclasses import dataclass
from typing import Any, Dict, List, Tuple

import numpy as np

#: The track classes a train is drawn on, and the parameters of each (besides the seeds).
TRACK_CLASSES: Dict[str, Dict[str, Any]] = {
    'smooth': {},
    'fra4': {'rail_psd': 'fra4'},
    'fra5': {'rail_psd': 'fra5'},
    'fra6': {'rail_psd': 'fra6'},
    'german_low': {'rail_psd': 'german_low'},
    'german_high': {'rail_psd': 'german_high'},
    'weld_dip': {},                     # weld_dip_depth_mm drawn in WELD_DIP_MM
}
#: The dipped weld's depth, uniform in [lo, hi] mm, at its default place in the site.
WELD_DIP_MM = (0.5, 2.0)
#: The sleepers over which the benchmark's site has a rail accelerometer (the instrumented ones).
ACCELEROMETER_SLEEPERS = tuple(range(27, 37))
#: Seeds are drawn in [0, SEED_SPAN).
SEED_SPAN = 2 ** 31 - 1
#: The wheel radius the rounded flats' depths are worked out with [m] (the wagon's).
WAGON_WHEEL_RADIUS_M = 0.495


@dataclass(frozen=True)
class Preset:
    """The distributions of a dataset's trains (see the module docstring)."""

    name: str
    trains: int
    wagons: Tuple[int, int]                 # inclusive
    speed_kmh: Tuple[float, float]
    loaded_probability: float
    flat_probability: float
    flat_length_mm: Tuple[float, float]
    sample_rates_hz: Tuple[float, ...]
    test_fraction: float
    headway_s: float                        # quiet track after each train in its bag


PRESETS: Dict[str, Preset] = {
    'small': Preset('small', trains=6, wagons=(1, 2), speed_kmh=(40.0, 160.0),
                    loaded_probability=0.6, flat_probability=0.15,
                    flat_length_mm=(1.0, 100.0), sample_rates_hz=(2000.0,),
                    test_fraction=0.35, headway_s=0.1),
    'standard': Preset('standard', trains=800, wagons=(2, 5), speed_kmh=(40.0, 160.0),
                       loaded_probability=0.6, flat_probability=0.08,
                       flat_length_mm=(1.0, 100.0), sample_rates_hz=(2000.0,),
                       test_fraction=0.3, headway_s=0.1),
}


@dataclass(frozen=True)
class DrawnTrain:
    """Train ``index`` of a dataset: its consist (train-file lines), parameters and labels."""

    index: int
    vehicles: Tuple[str, ...]               # one flow mapping per wagon, front to back
    params: Dict[str, Any]                  # the case's parameters besides the train file
    track_class: str
    split: str


def _rng(seed: int, index: int, stream: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([seed, index, stream]))


def chord_depth_mm(length_mm: float, radius_m: float = WAGON_WHEEL_RADIUS_M) -> float:
    """Return the depth of a chord flat of ``length_mm`` on a wheel of ``radius_m`` (Eq. 31)."""
    half = 0.5e-3 * length_mm
    return 1e3 * (radius_m - math.sqrt(radius_m ** 2 - half ** 2))


def accelerometer_positions_m() -> list:
    """Return the places of the benchmark site's rail accelerometers [m] (the sleepers')."""
    from .. import schema
    spacing = schema.defaults('wagon')['sleeper_spacing_m']
    return [round((j - 1) * spacing, 9) for j in ACCELEROMETER_SLEEPERS]


def draw_train(preset: Preset, seed: int, index: int) -> DrawnTrain:
    """Return train ``index`` of the dataset of ``preset`` and ``seed`` (module docstring)."""
    rng = _rng(seed, index, 0)
    wagons = int(rng.integers(preset.wagons[0], preset.wagons[1] + 1))
    loads = rng.random(wagons) < preset.loaded_probability
    flatted = rng.random((wagons, 4)) < preset.flat_probability
    lengths = rng.uniform(*preset.flat_length_mm, size=(wagons, 4))
    angles = rng.uniform(0.0, 360.0, size=(wagons, 4))
    shape = 'rounded' if rng.random() < 0.5 else 'chord'
    speed = float(rng.uniform(*preset.speed_kmh))
    track = list(TRACK_CLASSES)[int(rng.integers(len(TRACK_CLASSES)))]
    rate = float(preset.sample_rates_hz[int(rng.integers(len(preset.sample_rates_hz)))])
    phase = float(rng.random())
    sensor_seed, rail_seed = (int(v) for v in rng.integers(0, SEED_SPAN, size=2))
    dip = float(rng.uniform(*WELD_DIP_MM))
    split = 'test' if _rng(seed, index, 1).random() < preset.test_fraction else 'train'
    lengths = np.where(flatted, np.round(lengths, 1), 0.0)
    params: Dict[str, Any] = {'speed_kmh': round(speed, 3), 'sensor_model': 'daq',
                              'sensor_seed': sensor_seed, 'sample_rate_hz': rate,
                              'first_train_delay_s': round(phase / rate, 9),
                              'train_headway_s': preset.headway_s,
                              'rail_accelerometer_positions_m': accelerometer_positions_m(),
                              **TRACK_CLASSES[track]}
    if 'rail_psd' in params:
        params['rail_psd_seed'] = rail_seed
    if track == 'weld_dip':
        params['weld_dip_depth_mm'] = round(dip, 3)
    if shape == 'rounded' and flatted.any():
        first = float(lengths[flatted][0])
        lengths = np.where(flatted, first, 0.0)
        params['rounded_flat_depth_mm'] = round(chord_depth_mm(first), 6)
    vehicles = []
    for w in range(wagons):
        vehicles.append(
            '{type: wagon, load: %s, axle_flat_lengths_mm: [%s], axle_flat_angles_deg: [%s], '
            'flat_shape: %s}' % ('loaded' if loads[w] else 'empty',
                                 ', '.join(f'{v:g}' for v in lengths[w]),
                                 ', '.join(f'{v:.3f}' for v in angles[w]), shape))
    return DrawnTrain(index, tuple(vehicles), params, track, split)


def train_file_text(train: DrawnTrain, seed: int, preset: Preset) -> str:
    """Return the train file of a drawn train (docs/TRAINS.md's format)."""
    head = (f'# Train {train.index} of the {preset.name} detector-benchmark dataset of seed '
            f'{seed}\n# (wheelflat-sim dataset), drawn as docs/BENCHMARK.md says.\n')
    return head + 'vehicles:\n' + ''.join(f'  - {line}\n' for line in train.vehicles)


def draw_trains(preset: Preset, seed: int, count: int) -> List[DrawnTrain]:
    """Return the first ``count`` trains of the dataset of ``preset`` and ``seed``."""
    return [draw_train(preset, seed, i) for i in range(count)]
