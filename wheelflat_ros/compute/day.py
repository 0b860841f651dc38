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

"""A day at the site: the trains of a timetable and the quiet track between them, as chunks.

:class:`TrainDay` reads the trains of a parameter set under
``vehicle_model: train`` (``train_file`` or ``timetable_file``, once:
schema.traffic_of), builds one
:class:`~wheelflat_ros.solver.train.TrainSimulation` for them and yields the
chunks a site records: each train's passage (its samples, the labels of the
wheel slots, and on its last chunk the site's report of the whole train,
wayside.train_report), then ``headway_s`` of quiet track
(topics.chunks.quiet_chunks), through one acquisition chain, the steps
numbered continuously and each span starting where the last ended
(:attr:`TrainDay.position`), so that the node can play the day a train at
a time and ``wheelflat-sim record`` write it into a bag.  No ROS import.
"""

import json
import math
import time
from typing import Any, Dict, Iterator, List, Optional

import numpy as np

from .. import schema
from ..solver.record import Record, record_sizes
from ..solver.train import AXLES, TrainSimulation
from ..topics.chunks import Chunk, make_chunk, quiet_chunks, SLOT_LABELS, train_info
from ..wayside.acquisition import acquisition_for
from ..wayside.sampling import SamplingPlan
from ..wayside.train_report import TrainReporter


class TrainDay:
    """The trains of a parameter set and the one simulation that runs them."""

    def __init__(self, params: Dict[str, Any]):
        self.params = params
        self.timetable = schema.traffic_of(params)
        entries = self.timetable.entries
        types = {t for e in entries for t in e.consist.types}
        if len(types) != 1:
            raise schema.ParameterError(
                f"parameter 'timetable_file': its trains use {len(types)} kinds of wagon, "
                'allowed one (the section holds wagons of one kind)')
        longest = max([max(v.axle_flat_lengths_mm) for e in entries
                       for v in e.consist.vehicles]
                      + [e.random_flat_length_mm[1] for e in entries
                         if e.random_flat_length_mm is not None])
        self.sim = TrainSimulation(params, types.pop(), longest)
        self.integrator = self.sim.integrator
        #: The quiet track before the day's first train, in steps (first_train_delay_s)
        self.lead_steps = int(round(params['first_train_delay_s'] / self.integrator.dt))
        #: Where the day stands: (next solver step, its start [ns], next train's number)
        self.position = (1, 0, 0)

    def train_first_step(self, k: int, step: int) -> int:
        """Return train ``k``'s first step when the day stands at ``step`` (after the lead)."""
        return step + self.lead_steps if k == 0 and step == 1 else step

    def sample_phase(self, first_step: int, plan: SamplingPlan) -> float:
        """Return where a train starting at ``first_step`` falls between two samples, in [0, 1).

        0: its first step is a sample's; the fraction of the sample interval
        it comes after the last sample otherwise.
        """
        return ((first_step - 1) % plan.sample_step) / plan.sample_step

    def passage_steps(self, k: int) -> int:
        """Return the solver steps of train ``k``'s passage (without its headway)."""
        train = self.timetable.train(k)
        axles = train.consist.axle_positions_m
        span = self.sim.ramp[3] + (axles[-1] - axles[0]) - self.sim.ramp[0]
        return int(math.floor(span / (train.speed_kmh / 3.6 * self.integrator.dt) + 1e-9))

    def headway_steps(self, k: int) -> int:
        """Return the solver steps of the quiet track after train ``k``."""
        return int(round(self.timetable.train(k).headway_s / self.integrator.dt))

    def total_steps(self, trains: Optional[int], duration_s: Optional[float]) -> int:
        """Return the steps of ``trains`` trains and their headways, or of ``duration_s``."""
        if duration_s is not None:
            return int(round(duration_s / self.integrator.dt))
        count = 1 if trains is None else trains
        return self.lead_steps + sum(self.passage_steps(k) + self.headway_steps(k)
                                     for k in range(count))

    def acquisition(self, plan: SamplingPlan):
        """Return a new acquisition chain for the site (None with ``sensor_model: ideal``)."""
        columns = [j - 1 for j in self.params['instrumented_sleepers']]
        return acquisition_for(self.params, self.sim.model, plan.rate_hz, columns)

    def start(self, k: int):
        """Return train ``k``'s passage (solver.train.TrainPassage) at its start."""
        train = self.timetable.train(k)
        return self.sim.start_passage(train.consist, train.speed_kmh,
                                      np.radians(train.flat_angles_deg))

    def chunks(self, plan: SamplingPlan, trains: Optional[int] = None,
               duration_s: Optional[float] = None, acquisition=None,
               records=None, tap=None) -> Iterator[Chunk]:
        """Yield the chunks of ``trains`` trains (default 1) or of ``duration_s`` seconds.

        From :attr:`position` on (the day's start at first), which it keeps
        up to date after each train and each quiet span.  Each train is
        followed by its headway of quiet track; ``acquisition`` is the site's
        chain (:meth:`acquisition`; a new one if None), so that its filters
        and noise run on from one call to the next.  ``records(k, first
        step)``, if given, returns train k's solver output computed elsewhere
        (:func:`compute_train`: a worker process) instead of running it here;
        the chunks are the same to the last bit.  The day's first train
        comes after ``first_train_delay_s`` of quiet track.  ``tap(k, passage,
        record, slot map)``, if given, sees each of train k's solver records
        before its chunk is made (the ground truth at every recorded step).  Raises
        SolverError from the solver.
        """
        p, sim = self.params, self.sim
        columns = [j - 1 for j in p['instrumented_sleepers']]
        if acquisition is None:
            acquisition = self.acquisition(plan)
        budget = math.inf if duration_s is None else int(round(duration_s / plan.dt))
        count = 1 if trains is None and duration_s is None else trains
        step, start_ns, k = self.position
        done_total, first_k = 0, k
        lead = int(min(self.train_first_step(k, step) - step, budget))
        if lead > 0:                    # the quiet track before the day's first train
            train = self.timetable.train(k)
            info = train_info(k, start_ns, p, sim.model, train.consist, train.speed_kmh,
                              train.headway_s)
            yield from quiet_chunks(plan, info, record_sizes(sim.model), step, lead, columns,
                                    acquisition)
            step += lead
            done_total += lead
            start_ns += int(round(lead * plan.dt * 1e9))
            self.position = (step, start_ns, k)
        while (count is None or k - first_k < count) and done_total < budget:
            train = self.timetable.train(k)
            passage = self.start(k)
            info = train_info(k, start_ns, p, passage.model, train.consist, train.speed_kmh,
                              train.headway_s)
            reporter = TrainReporter(p, passage.model, passage, train=k)
            labels = slot_labels(passage)
            first_step = step
            source = (train_records(passage, plan, first_step, budget - done_total)
                      if records is None else records(k, first_step))
            for record, slots, done, wall, final in source:
                if tap is not None:
                    tap(k, passage, record, slots)
                step += done
                done_total += done
                chunk = make_chunk(record, first_step, info, plan, columns, final, wall, done,
                                   acquisition, labels[slots].reshape(len(slots), -1))
                reporter.add(record, slots, chunk)
                if final:
                    chunk.report = reporter.reports()
                yield chunk
            start_ns += int(round((step - first_step) * plan.dt * 1e9))
            self.position = (step, start_ns, k)
            quiet = int(min(self.headway_steps(k), budget - done_total))
            if quiet > 0:
                quiet_info = info._replace(start_ns=start_ns)
                for chunk in quiet_chunks(plan, quiet_info, record_sizes(sim.model), step,
                                          quiet, columns, acquisition):
                    yield chunk
                step += quiet
                done_total += quiet
                start_ns += int(round(quiet * plan.dt * 1e9))
            k += 1
            self.position = (step, start_ns, k)


def slot_labels(passage) -> np.ndarray:
    """Return the labels of each train wheel (SLOT_LABELS), a row of zeros last for a free slot.

    Indexed by a slot map's entries (-1: the last row).
    """
    consist = passage.consist
    rows = []
    for j in range(consist.axle_count):
        vehicle = consist.vehicles[j // AXLES]
        rows.append((j + 1, vehicle.index + 1, j % AXLES + 1,
                     vehicle.axle_flat_lengths_mm[j % AXLES], passage.wheels.loads[j]))
    table = np.array(rows + [(0.0,) * len(SLOT_LABELS)], dtype=np.float64)
    return table


def train_records(passage, plan: SamplingPlan, first_step: int, budget=math.inf):
    """Yield a train's solver output chunk by chunk: (record, slot map, steps, wall s, last).

    The record holds the steps of the node's record grid (numbered from
    ``first_step``); at most ``budget`` steps.
    """
    done_total = 0
    while not passage.done and done_total < budget:
        began = time.perf_counter()
        before = passage.steps
        record, slots = passage.advance(int(min(plan.chunk_steps, budget - done_total)),
                                        record_every=plan.record_step,
                                        friction_every=plan.sample_step,
                                        record_phase=first_step - 1)
        done = passage.steps - before
        if done == 0:
            return
        done_total += done
        yield record, slots, done, time.perf_counter() - began, passage.done


#: The days a worker process holds, by their parameters (compute_train).
_DAYS: Dict[str, TrainDay] = {}


def compute_train(job) -> List[tuple]:
    """Compute one train in a worker: its solver output as :func:`train_records` gives it.

    ``job`` = (params, train number k, its first step, the sampling plan);
    returns [(record rows, record sizes, slot map, steps, wall s, last)].  The
    worker keeps the day of each parameter set it was given (the model is
    built once).
    """
    params, k, first_step, plan = job
    key = json.dumps(params, sort_keys=True, default=str)
    day = _DAYS.get(key)
    if day is None:
        day = _DAYS[key] = TrainDay(params)
    passage = day.start(k)
    return [(record.rows, record.sizes, slots, done, wall, final)
            for record, slots, done, wall, final in train_records(passage, plan, first_step)]


def from_worker(output) -> Iterator[tuple]:
    """Return :func:`compute_train`'s output as :func:`train_records` yields it."""
    for rows, sizes, slots, done, wall, final in output:
        yield Record.from_rows(rows, **sizes), slots, done, wall, final
