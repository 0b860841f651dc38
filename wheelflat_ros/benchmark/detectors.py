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

"""The benchmark's baseline detectors: a score per wheel from what the site recorded.

* ``wild``: the site's wheel impact load detector (wayside.report), its
  peak wheel load in kN as the score: the differential shear of the
  bridges plus the load cell, its peak from the peak-hold channels, so
  it does not depend on the sample phase.  Read from the dataset's wheel
  table (the report each train's bag holds).
* ``wild-inertia``: the same differential shear with the rail's inertia
  between the bridges put back, from the accelerometer over the segment's
  sleeper: S_a - S_b + F_j - rho A (x_b - x_a) a_j at each published
  sample (all three through the same anti-alias filter), its peak [kN]
  (:func:`inertia_peak`).  It needs an accelerometer over each
  instrumented sleeper, as the dataset's site has.
* ``accel-outlier``: an unsupervised detector in the manner of the
  virtual wayside systems of the literature (features of the rail
  accelerations per wheel, an outlier distance from the sound wheels).
  Per wheel, the rail's vertical acceleration while it crosses the
  instrumented zone, each sample from the accelerometer nearest to it
  (:func:`zone_signal`), gives the features of :func:`accel_features`;
  a Gaussian model of the sound wheels of the training split (each
  feature standardised, the covariance by Ledoit-Wolf shrinkage) gives
  each wheel's Mahalanobis distance, the score.  The only labels it uses
  are the training split's, to pick its sound wheels.

:func:`detect` returns the detections table (train, car, axle, score)
that ``wheelflat-sim score`` takes.
"""

import math
import os
from concurrent.futures import ProcessPoolExecutor
from typing import List, Sequence

import numpy as np

from .bag_wheels import read_train_bag
from ..sweep import store

#: The detectors :func:`detect` knows.
DETECTORS = ('wild', 'wild-inertia', 'accel-outlier')
#: The order of the autoregressive model of a wheel's acceleration signal.
AR_ORDER = 4
#: Names of the features of :func:`accel_features`, in order.
FEATURES = (('log_rms', 'log_crest', 'log_kurtosis')
            + tuple(f'ar_{k}' for k in range(1, AR_ORDER + 1))
            + ('log_ar_residual', 'log_speed'))


def accel_features(signal: np.ndarray, speed_kmh: float, order: int = AR_ORDER) -> np.ndarray:
    """Return the features of one wheel's acceleration signal (:data:`FEATURES`).

    The signal less its mean, a: the log of its RMS, of its crest factor
    max|a| / RMS and of its kurtosis mean(a^4) / RMS^4 (an impact raises
    all three); the coefficients of its autoregressive model of ``order``
    (least squares on a / RMS) and the log of that model's residual
    variance (an impact is what the model does not predict); and the log of
    the measured speed, so that the model of the sound wheels can follow
    the speed.  NaN for a signal shorter than 4 ``order`` samples.
    """
    a = np.asarray(signal, dtype=np.float64)
    if a.size < 4 * order or not math.isfinite(speed_kmh) or speed_kmh <= 0.0:
        return np.full(len(FEATURES), np.nan)
    a = a - a.mean()
    rms = math.sqrt(float(np.mean(a * a)))
    if rms == 0.0:
        return np.full(len(FEATURES), np.nan)
    z = a / rms
    lagged = np.column_stack([z[order - k - 1:z.size - k - 1] for k in range(order)])
    target = z[order:]
    coef, *_ = np.linalg.lstsq(lagged, target, rcond=None)
    residual = float(np.mean((target - lagged @ coef) ** 2))
    return np.concatenate((
        [math.log(rms), math.log(float(np.max(np.abs(a))) / rms),
         math.log(float(np.mean(z ** 4)))], coef,
        [math.log(max(residual, 1e-12)), math.log(speed_kmh)]))


def zone_signal(positions: np.ndarray, rows: np.ndarray, accel: np.ndarray,
                accelerometers_m: np.ndarray) -> np.ndarray:
    """Return a wheel's acceleration over the zone: each sample from the nearest accelerometer.

    ``positions`` and ``rows``: where the wheel was at which site sample;
    the zone runs from half a spacing before the first accelerometer to
    half a spacing past the last.
    """
    spacing = float(np.min(np.diff(accelerometers_m))) if accelerometers_m.size > 1 else 1.0
    inside = ((positions >= accelerometers_m[0] - 0.5 * spacing)
              & (positions <= accelerometers_m[-1] + 0.5 * spacing))
    nearest = np.argmin(np.abs(positions[inside, None] - accelerometers_m[None, :]), axis=1)
    return accel[rows[inside], nearest]


def site_segments(params) -> list:
    """Return the site's bridge segments (wayside.report.segments) of a case's parameters."""
    from ..wayside.report import segments, Site
    spacing = params['sleeper_spacing_m']
    return segments(Site(
        bridge_x=np.array([(c - 0.5) * spacing for c in params['shear_bridge_cribs']]),
        cell_x=np.array([(j - 1) * spacing for j in params['instrumented_sleepers']]),
        wheel_radius=params['wheel_radius_m']))


def inertia_peak(bag, rows: np.ndarray, positions: np.ndarray, segs, mass_per_m: float,
                 accelerometer_of_cell: Sequence[int]) -> float:
    """Return a wheel's peak of S_a - S_b + F_j - m (x_b - x_a) a_j over the segments [kN].

    The rail segment's equilibrium (accelerations upwards positive); a_j
    from the accelerometer over cell j.  NaN if the wheel was in no segment.
    """
    best = -math.inf
    for xa, xb, a, b, j in segs:
        r = rows[(positions >= xa) & (positions < xb)]
        if r.size:
            load = (bag.shear[r, a] - bag.shear[r, b] + bag.cells[r, j]
                    - mass_per_m * (xb - xa) * bag.accel[r, accelerometer_of_cell[j]])
            best = max(best, float(load.max()))
    return best / 1e3 if math.isfinite(best) else math.nan


def _train_scores(job) -> List[tuple]:
    """Return (train, car, axle, features or score) of each wheel of one train (a worker's task).

    ``kind`` 'features' (accel-outlier's) or 'inertia' (wild-inertia's peak).
    """
    kind, bag_dir, train, wheels, params = job
    accelerometers_m = np.asarray(params['rail_accelerometer_positions_m'], dtype=np.float64)
    bag = read_train_bag(bag_dir, accelerometers_m.size)
    if kind == 'inertia':
        segs = site_segments(params)
        cells = [(j - 1) * params['sleeper_spacing_m'] for j in params['instrumented_sleepers']]
        of_cell = [int(np.argmin(np.abs(accelerometers_m - x))) for x in cells]
        if np.max(np.abs(accelerometers_m[of_cell] - np.array(cells))) > 1e-6:
            raise ValueError('wild-inertia needs a rail accelerometer over each instrumented '
                             'sleeper (rail_accelerometer_positions_m), as the dataset has')
        mass = params['rail_density_kg_m3'] * params['rail_area_m2']
    out = []
    for car, axle, axle_in_train, speed in wheels:
        rows, positions = bag.wheels.get(int(axle_in_train), (np.empty(0, int), np.empty(0)))
        if kind == 'inertia':
            value = inertia_peak(bag, rows, positions, segs, mass, of_cell)
        else:
            value = accel_features(zone_signal(positions, rows, bag.accel, accelerometers_m),
                                   speed)
        out.append((train, car, axle, value))
    return out


def _per_train(root: str, wheels, kind: str, workers: int) -> List[tuple]:
    """Return :func:`_train_scores` of every train of the dataset, in train order."""
    import pandas as pd
    jobs = []
    for train, rows in wheels.groupby('train', sort=True):
        case = rows['case_id'].iloc[0]
        params = store.read_case(store.SweepDir(root).case(case))['params']
        speeds = pd.to_numeric(rows['report_speed_kmh'], errors='coerce')
        jobs.append((kind, os.path.join(root, store.CASES, case, store.BAG), int(train),
                     [(int(c), int(a), int(t), float(s)) for c, a, t, s in
                      zip(rows['car'], rows['axle'], rows['axle_in_train'], speeds)],
                     params))
    results: List[tuple] = []
    if workers > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            for part in pool.map(_train_scores, jobs):
                results.extend(part)
    else:
        for job in jobs:
            results.extend(_train_scores(job))
    return results


def wild_inertia_scores(root: str, wheels, workers: int = 1):
    """Return the ``wild-inertia`` detections: each wheel's corrected peak [kN]."""
    import pandas as pd
    results = _per_train(root, wheels, 'inertia', workers)
    table = pd.DataFrame(results, columns=['train', 'car', 'axle', 'score'])
    # a wheel in no segment scores below every measured one
    return table.fillna({'score': 0.0})


def wild_scores(wheels) -> 'object':
    """Return the ``wild`` detections: the site report's peak wheel load [kN] per wheel."""
    import pandas as pd
    peak = pd.to_numeric(wheels['report_peak_load_kN'], errors='coerce')
    # a wheel the site could not measure scores below every measured one
    score = peak.fillna(0.0)
    return pd.DataFrame({'train': wheels['train'], 'car': wheels['car'],
                         'axle': wheels['axle'], 'score': score})


def accel_outlier_scores(root: str, wheels, workers: int = 1):
    """Return the ``accel-outlier`` detections of the dataset in ``root`` (module docstring)."""
    import pandas as pd
    from sklearn.covariance import LedoitWolf
    results = _per_train(root, wheels, 'features', workers)
    keys = pd.DataFrame([(t, c, a) for t, c, a, _ in results], columns=['train', 'car', 'axle'])
    features = np.array([f for *_, f in results])
    table = wheels.set_index(['train', 'car', 'axle'])
    labels = table.loc[list(map(tuple, keys.to_numpy()))]
    usable = np.all(np.isfinite(features), axis=1)
    fit = usable & (labels['split'].to_numpy() == 'train') & \
        (labels['flat_length_mm'].to_numpy() == 0.0)
    if fit.sum() <= len(FEATURES):
        raise ValueError(f'accel-outlier needs more sound wheels in the training split than '
                         f'its {len(FEATURES)} features to fit its model, the dataset has '
                         f'{fit.sum()}')
    mean = features[fit].mean(axis=0)
    scale = features[fit].std(axis=0)
    scale[scale == 0.0] = 1.0
    model = LedoitWolf().fit((features[fit] - mean) / scale)
    score = np.zeros(features.shape[0])
    score[usable] = np.sqrt(model.mahalanobis((features[usable] - mean) / scale))
    return keys.assign(score=score)


def detect(root: str, name: str, wheels, workers: int = 1):
    """Return the detections (train, car, axle, score) of detector ``name`` on the dataset."""
    if name == 'wild':
        return wild_scores(wheels)
    if name == 'wild-inertia':
        return wild_inertia_scores(root, wheels, workers)
    if name == 'accel-outlier':
        return accel_outlier_scores(root, wheels, workers)
    raise ValueError(f'unknown detector {name!r}, allowed {", ".join(DETECTORS)}')
