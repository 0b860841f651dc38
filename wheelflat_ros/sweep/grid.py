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

"""The grid of a sweep: ``--grid NAME=V1,V2,...`` or ``--grid NAME=START:STOP:STEP``.

Values are read by the schema's own rules (:meth:`Parameter.validate`, as
``--set`` reads them).  A range is inclusive of STOP within half a step and
exists for numeric parameters only; its values are rounded to 12
significant digits, so 0.1:0.3:0.1 gives 0.1, 0.2, 0.3 and not
0.30000000000000004.  :func:`expand` resolves every combination with
:func:`~wheelflat_ros.schema.resolve` before anything runs, so a bad value
or a bad combination anywhere in the grid is one error naming it; a case
whose record would exceed the solver's limit (``solver.record.MAX_RECORD_BYTES``:
a case keeps its passage's every step) is one too.  :func:`check_files` reads
the files they name (a measured rail profile).
"""

import itertools
import math
from typing import Any, Dict, List, Mapping, Sequence

from .. import schema
from ..schema import ParameterError
from ..solver.record import check_record_size

#: Parameter types a grid can sweep (a list parameter has commas of its own).
GRID_TYPES = ('float', 'int', 'bool', 'str', 'path')
#: The most cases one sweep may have (a typing mistake in a range, not a plan).
MAX_CASES = 1_000_000


def _range(where: str, param, raw: str) -> List[Any]:
    """Return the values of ``START:STOP:STEP`` as text, validated later."""
    parts = raw.split(':')
    if param.type not in ('float', 'int'):
        raise ParameterError(f'{where}: a range START:STOP:STEP needs a numeric parameter, '
                             f'{param.name!r} is {param.type}; list the values V1,V2,...')
    try:
        if len(parts) != 3:
            raise ValueError
        start, stop, step = (float(p) for p in parts)
    except ValueError:
        raise ParameterError(f'{where}: expected START:STOP:STEP (three numbers)') from None
    if not all(math.isfinite(x) for x in (start, stop, step)) or step <= 0 or stop < start:
        raise ParameterError(f'{where}: expected finite numbers with START <= STOP and '
                             'STEP > 0')
    count = int(math.floor((stop - start) / step + 0.5)) + 1
    if count > MAX_CASES:
        raise ParameterError(f'{where}: {count} values, allowed at most {MAX_CASES}')
    values = [float(f'{start + i * step:.12g}') for i in range(count)]
    if param.type == 'int':
        if any(not v.is_integer() for v in values):
            raise ParameterError(f'{where}: {param.name!r} is an integer, the range gives '
                                 'fractions')
        return [int(v) for v in values]
    return values


def parse_grid(texts: Sequence[str]) -> Dict[str, List[Any]]:
    """Return ``{name: [values...]}`` of the ``--grid`` options, in order; or raise."""
    grid: Dict[str, List[Any]] = {}
    if not texts:
        raise ParameterError('--grid: the grid is empty; give at least one --grid '
                             'NAME=V1,V2,... or NAME=START:STOP:STEP')
    for text in texts:
        where = f'--grid {text!r}'
        name, sep, raw = text.partition('=')
        name, raw = name.strip(), raw.strip()
        if not sep or not name:
            raise ParameterError(f'{where}: expected NAME=V1,V2,... or NAME=START:STOP:STEP')
        try:
            param = schema.lookup(name)
        except ParameterError as exc:
            raise ParameterError(f'{where}: {exc}') from None
        if param.type not in GRID_TYPES:
            raise ParameterError(f'{where}: {name!r} is a list parameter; set it with --set')
        if name in grid:
            raise ParameterError(f'{where}: {name!r} is in the grid twice')
        if not raw:
            raise ParameterError(f'{where}: no values; expected NAME=V1,V2,... or '
                                 'NAME=START:STOP:STEP')
        if ':' in raw and param.type in ('float', 'int'):
            texts_or_values = _range(where, param, raw)
        else:
            texts_or_values = [v.strip() for v in raw.split(',')]
        values = []
        for item in texts_or_values:
            if isinstance(item, str) and not item:
                raise ParameterError(f'{where}: an empty value in the list')
            try:
                value = param.validate(item)
            except ParameterError as exc:
                raise ParameterError(f'{where}: value {item!r}: {exc}') from None
            if value in values:
                raise ParameterError(f'{where}: value {item!r} is in the list twice')
            values.append(value)
        grid[name] = values
    return grid


def combinations(grid: Mapping[str, Sequence[Any]]) -> List[Dict[str, Any]]:
    """Return every combination of the grid values, the last name varying fastest."""
    names = list(grid)
    total = math.prod(len(v) for v in grid.values())
    if total > MAX_CASES:
        raise ParameterError(f'--grid: {total} cases, allowed at most {MAX_CASES}')
    return [dict(zip(names, values)) for values in itertools.product(*grid.values())]


def expand(grid: Mapping[str, Sequence[Any]], values: Mapping[str, Any]) -> List[Dict[str, Any]]:
    """Return the resolved parameters of every case: ``values`` with its grid values, resolved.

    ``values`` are the fixed parameters as given (each valid, not resolved:
    a grid may supply what they need, a ``train_file`` to a
    ``vehicle_model: train``).  Raises ParameterError naming the
    combination whose values the schema refuses, or without a combination
    when the fixed values are refused whatever the grid gives.
    """
    try:
        schema.resolve(values)
        fixed_error = None
    except ParameterError as exc:
        fixed_error = str(exc)
    cases = []
    for combo in combinations(grid):
        try:
            case = schema.resolve(dict(values, **combo))
            check_record_size(case, schema.passage_steps(case))
            cases.append(case)
        except ParameterError as exc:
            if str(exc) == fixed_error or not combo:
                raise
            text = ', '.join(f'{n}={_text(v)}' for n, v in combo.items())
            raise ParameterError(f'--grid case {text}: {exc}') from None
    return cases


def check_files(grid: Mapping[str, Sequence[Any]], cases: Sequence[Mapping[str, Any]]) -> None:
    """Read every file the cases' parameters name, as ``run`` reads it before it starts.

    The measured rail profile (``rail_profile_csv``) is read and checked
    against each case's track once per distinct file, offset and track
    length; the trains of a case of ``vehicle_model: train`` are read
    and checked (schema.traffic_of).  Raises ParameterError
    naming the first combination refused.
    """
    from ..model.irregularity import read_rail_profile, track_length_m
    from ..schema import traffic_of
    seen = set()
    for values, params in zip(combinations(grid), cases):
        key = (params['rail_profile_csv'], params['rail_profile_offset_m'],
               track_length_m(params))
        reads = []
        if key[0] and key not in seen:
            reads.append(lambda params=params: read_rail_profile(params))
            seen.add(key)
        if params['vehicle_model'] == 'train':
            reads.append(lambda params=params: traffic_of(params))
        for read in reads:
            try:
                read()
            except ParameterError as exc:
                combo = ', '.join(f'{n}={_text(v)}' for n, v in values.items())
                raise ParameterError(f'--grid case {combo}: {exc}' if combo else str(exc)) \
                    from None


def _text(value: Any) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return f'{value:g}'
    return str(value)
