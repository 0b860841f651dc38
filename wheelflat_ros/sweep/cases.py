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

"""One case of a sweep, run in a Dask worker (or in the client with ``--workers 0``).

:func:`run_case` builds a :class:`~wheelflat_ros.solver.simulation.Simulation`
of the case's resolved parameters, runs its K passages one after another on
it (so the entry flat angles are drawn from ``random_seed`` in order, as
``record --passages K`` and the node draw them), and writes the case
directory through a temporary sibling (:func:`.store.begin_case`).  Without
bags each passage is ``Simulation.run`` and its summary
:func:`~wheelflat_ros.analysis.summary.run_summary`, the code path of
``wheelflat-sim run``.  With bags each passage is advanced once, recording
every step: the summary comes from all the steps, the bag (``bag/``, the
writer of ``wheelflat-sim record``) from the steps on the node's record
grid, the rows ``advance(record_every=...)`` would have kept.

A case of ``vehicle_model: train`` runs its first K trains instead
(:func:`.trains.run_trains`: the day as ``record`` plays it, a summary per
train).

Any exception of a case becomes its ``error.txt`` (one line); the worker
goes on with the next case.  The kernels load from numba's on-disk cache
the first time a worker imports the solver, never per case.
"""

import json
import math
import os
import shutil
import time
from typing import Any, Dict, Mapping

import numpy as np

from . import store
from ..compute import errors


def one_line(exc: BaseException) -> str:
    """Return an exception as one line of text (a failed run's says so, others their type)."""
    from ..solver.simulation import SolverError
    if isinstance(exc, SolverError):
        return 'the run failed: ' + ' '.join(str(exc).split())
    return errors.one_line(exc)


def _dump(path: str, data: Any) -> None:
    with open(path, 'w', encoding='utf-8') as stream:
        json.dump(data, stream, indent=2, allow_nan=False)
        stream.write('\n')


def wheel_angles_deg(passage) -> list:
    """Return every wheel's entry flat angle of a passage, axle 1 first [deg]."""
    return [math.degrees(float(a)) for a in passage.flat_angles_rad]


def _track_angles(sim, angles) -> None:
    """Make ``sim.start_passage`` note every wheel's entry flat angle of each passage (deg)."""
    start = sim.start_passage

    def start_passage(flat_angle_rad=None):
        passage = start(flat_angle_rad)
        angles.append(wheel_angles_deg(passage))
        return passage

    sim.start_passage = start_passage


def run_passages(params: Mapping[str, Any], passages: int):
    """Return the summaries and entry angles of ``passages`` passages (``run``'s code path)."""
    from ..analysis.summary import run_summary
    from ..solver.simulation import Simulation
    sim = Simulation(dict(params))
    angles: list = []
    _track_angles(sim, angles)
    summaries = [run_summary(sim.run()) for _ in range(passages)]
    return summaries, angles


def run_passages_with_bag(params: Mapping[str, Any], passages: int, bag_dir: str):
    """Run the passages once, return their summaries and angles and write the bag."""
    from ..analysis.summary import run_summary
    from ..bags.record import on_record_grid, record_plan
    from ..bags.writer import BagWriter
    from ..topics.catalogue import topic_set
    from ..topics.chunks import make_chunk, passage_info
    from ..wayside.acquisition import acquisition_for
    from ..wayside.report import PassageReporter
    from ..solver.record import Record
    from ..solver.simulation import RunResult, Simulation

    sim = Simulation(dict(params))
    p = sim.params
    plan = record_plan(p)
    columns = [j - 1 for j in p['instrumented_sleepers']]
    acquisition = acquisition_for(p, sim.model, plan.rate_hz, columns)
    writer = BagWriter(bag_dir, plan, topic_set(p), publish_clock=p['publish_clock'])
    summaries, angles = [], []
    step, start_ns = 1, 0
    try:
        for index in range(passages):
            t0 = time.perf_counter()
            passage = sim.start_passage()
            angles.append(wheel_angles_deg(passage))
            info = passage_info(index, start_ns, p, sim.model, passage.flat_angle_rad,
                                passage.flat_angles_rad)
            first_step = step
            total = sim.passage_steps()
            reporter = PassageReporter(p, sim.model, passage.static_contact_forces)
            pieces, done, last_t = [], 0, 0.0
            while done < total and not passage.done:
                began = time.perf_counter()
                before = passage.steps
                record = passage.advance(min(plan.chunk_steps, total - done))
                advanced = passage.steps - before
                if advanced == 0:
                    break
                pieces.append(record)
                done += advanced
                step += advanced
                last_t = passage.time_s
                counts = before + 1 + np.arange(record.n_samples)
                final = done >= total or passage.done
                kept = on_record_grid(record, counts, first_step - 1, plan.record_step)
                chunk = make_chunk(kept, first_step, info, plan, columns, final,
                                   time.perf_counter() - began, advanced, acquisition)
                reporter.add(kept, chunk)           # the report `record` writes
                if passage.done:
                    chunk.report = reporter.reports()
                writer.write_chunk(chunk)
                writer.flush()
            record = Record.concatenate(pieces)
            result = RunResult(p, sim.model, record, passage.static_contact_force,
                               time.perf_counter() - t0, done, sim.integrator.dt,
                               passage.static_contact_forces)
            summaries.append(run_summary(result))
            start_ns += int(round(last_t * 1e9))
        writer.set_custom_data('wheelflat_ros.complete', 'true')
        writer.close()
    except BaseException:
        try:
            writer.abort()
        except Exception:           # already broken: the case directory goes anyway
            pass
        raise
    return summaries, angles


def run_case(root: str, cid: str, params: Dict[str, Any], passages: int,
             bags: bool, compress: bool = False) -> Dict[str, Any]:
    """Run case ``cid`` and write ``root/cases/<cid>/``; return its status.

    ``compress``: a train case's bag in zstd MCAP chunks (``record --compress``).

    Returns ``{'case_id', 'status' ('ok', 'failed' or 'existed'), 'error',
    'wall_s'}``; raises only if the case directory cannot be written.
    """
    from ..schema import params_yaml
    began = time.perf_counter()
    tmp = store.begin_case(root, cid)
    try:
        with open(os.path.join(tmp, store.PARAMS), 'w', encoding='utf-8') as stream:
            stream.write(params_yaml(params))
        error, summaries, angles = None, [], []
        bag = os.path.join(tmp, store.BAG) if bags else None
        try:
            if params.get('vehicle_model') == 'train':
                from .trains import run_trains
                summaries, angles = run_trains(params, passages, bag, compress)
            elif bags:
                summaries, angles = run_passages_with_bag(params, passages, bag)
            else:
                summaries, angles = run_passages(params, passages)
        except Exception as exc:        # noqa: B902 - any failure of a case is its result
            error = one_line(exc)
            shutil.rmtree(os.path.join(tmp, store.BAG), ignore_errors=True)
        wall = time.perf_counter() - began
        _dump(os.path.join(tmp, store.CASE_FILE),
              {'case_id': cid, 'passages': passages,
               'flat_angle_deg': [wheels[0] for wheels in angles],
               'flat_angles_deg': angles,
               'wall_time_s': wall})
        if error is None:
            _dump(os.path.join(tmp, store.SUMMARY),
                  summaries[0] if passages == 1 else summaries)
        else:
            with open(os.path.join(tmp, store.ERROR), 'w', encoding='utf-8') as stream:
                stream.write(error + '\n')
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    fresh = store.commit_case(root, cid, tmp)
    status = 'existed' if not fresh else ('failed' if error else 'ok')
    return {'case_id': cid, 'status': status, 'error': error or '', 'wall_s': wall}
