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

"""A case of trains: K trains of a day at the site, each summarised with its report.

Under ``vehicle_model: train`` a case's ``--passages K`` are the first K
trains of its day (``train_file`` or ``timetable_file``), each followed by
its headway of quiet track, played by :class:`~wheelflat_ros.compute.day.TrainDay`
as ``wheelflat-sim record`` plays them: the same chunks, through one
acquisition chain, so that a train's site report is the one the bag and the
node give.  With bags the chunks are written into the case's bag as they come.

Each train's summary (:func:`train_summary`, one entry of summary.json) holds
what the train was (its cars, axles, speed, flats), the site's report of it
(the train's status and every wheel's, the truth beside each) and, from
the solver's records, the truth over the whole passage: each wheel's peak
contact force and the peak pad force of each instrumented sleeper.
"""

import math
import time
from typing import Any, Dict, List, Mapping, Optional, Tuple

import numpy as np


def _plain(value):
    """Return a number for JSON: a Python float or int, None for NaN or infinity."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


class PassageTruth:
    """The truth of a train's passage from its solver records: peaks per wheel and sleeper."""

    def __init__(self, axle_count: int, sleepers):
        self.sleepers = list(sleepers)              # 0-based columns of the instrumented ones
        self.contact_peak_n = np.zeros(axle_count)
        self.pad_peak_n = np.full(len(self.sleepers), -math.inf)
        self.steps = 0

    def add(self, record, slots) -> None:
        """Take one chunk's record and slot map (the train wheel in each slot per row)."""
        slots = np.asarray(slots)
        if record.n_samples == 0:
            return
        force = record.every_wheel('contact_force')
        held = slots >= 0
        np.maximum.at(self.contact_peak_n, slots[held], force[held])
        pads = np.asarray(record.pad_force)[:, self.sleepers]
        self.pad_peak_n = np.maximum(self.pad_peak_n, pads.max(axis=0))


def train_summary(train, passage, report, truth: PassageTruth, instrumented,
                  wall_s: float, steps: int, sim_time_s: float) -> Dict[str, Any]:
    """Return one train's entry of summary.json (plain JSON values, forces in kN).

    ``train`` is the timetable's ScheduledTrain, ``passage`` its
    TrainPassage, ``report`` the site's TrainReport of it.
    """
    consist = train.consist
    flats = passage.wheel_flats()
    wheels = []
    for j, entry in enumerate(report.wheels):
        length, shape, depth = flats[j]
        values = dict(entry.key_values())
        values.update(level=entry.level, message=entry.line(), flat_length_mm=length,
                      flat_shape=shape if length > 0.0 else '',
                      flat_depth_mm=1e3 * depth,
                      flat_angle_deg=float(train.flat_angles_deg[j]),
                      static_load_kN=float(passage.wheels.loads[j]) / 1e3,
                      peak_contact_force_kN=float(truth.contact_peak_n[j]) / 1e3)
        wheels.append({k: _plain(v) for k, v in values.items()})
    head = dict(report.key_values())
    return {
        'train': int(train.number),
        'timetable_entry': int(train.entry_index),
        'cycle': int(train.cycle),
        'consist': consist.path,
        'cars': len(consist.vehicles),
        'axle_count': int(consist.axle_count),
        'mass_t': consist.mass_kg / 1e3,
        'speed_kmh': float(train.speed_kmh),
        'headway_s': float(train.headway_s),
        'flatted_wheels': len(train.flatted_axles),
        'longest_flat_mm': max(v for vehicle in consist.vehicles
                               for v in vehicle.axle_flat_lengths_mm),
        'report': {'level': report.level, 'message': report.line(),
                   **{k: _plain(v) for k, v in head.items()}},
        'wheels': wheels,
        'peak_contact_force_kN': float(truth.contact_peak_n.max()) / 1e3,
        'peak_pad_force_kN': {str(j): float(f) / 1e3
                              for j, f in zip(instrumented, truth.pad_peak_n)},
        'steps': int(steps),
        'sim_time_s': round(float(sim_time_s), 9),
        'wall_time_s': float(wall_s),
    }


def run_trains(params: Mapping[str, Any], trains: int, bag_dir: Optional[str] = None,
               compress: bool = False) -> Tuple[List[dict], List[List[float]]]:
    """Run a case's first ``trains`` trains; return their summaries and flat angles [deg].

    With ``bag_dir`` the day (trains and quiet track) is written there as
    ``wheelflat-sim record`` writes it (``compress``: in zstd MCAP chunks);
    a failure aborts the bag and raises.
    """
    from ..bags.record import record_plan
    from ..bags.writer import BagWriter
    from ..compute.day import TrainDay
    from ..topics.catalogue import topic_set

    day = TrainDay(dict(params))
    p = day.params
    plan = record_plan(p)
    instrumented = list(p['instrumented_sleepers'])
    writer = (BagWriter(bag_dir, plan, topic_set(p), publish_clock=p['publish_clock'],
                        compress=compress) if bag_dir else None)
    state: Dict[str, Any] = {}
    summaries: List[dict] = []
    angles: List[List[float]] = []

    def tap(k, passage, record, slots):
        if state.get('k') != k:
            state.update(k=k, truth=PassageTruth(day.timetable.train(k).consist.axle_count,
                                                 [j - 1 for j in instrumented]),
                         began=time.perf_counter(), steps=0, passage=passage,
                         first_step=day.position[0])
        state['truth'].add(record, slots)

    try:
        for chunk in day.chunks(plan, trains=trains, tap=tap):
            if writer is not None:
                writer.write_chunk(chunk)
                writer.flush()
            if not chunk.quiet:
                state['steps'] += chunk.steps
            if chunk.report is None:
                continue
            train = day.timetable.train(state['k'])
            summary = train_summary(
                train, state['passage'], chunk.report, state['truth'], instrumented,
                time.perf_counter() - state['began'], state['steps'],
                state['steps'] * plan.dt)
            summary.update(first_step=int(state['first_step']),
                           sample_phase=day.sample_phase(state['first_step'], plan))
            summaries.append(summary)
            angles.append([float(a) for a in train.flat_angles_deg])
        if writer is not None:
            writer.set_custom_data('wheelflat_ros.complete', 'true')
            writer.close()
    except BaseException:
        if writer is not None:
            try:
                writer.abort()
            except Exception:           # already broken: the case directory goes anyway
                pass
        raise
    return summaries, angles
