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

"""The columns every row of a sweep's tables starts with: the case, its name, the swept values."""

from typing import Any, Dict, Mapping, Sequence


def value_text(value: Any) -> str:
    """Return a parameter value as the case's name writes it (``80``, ``0.1``, ``true``)."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return f'{value:.12g}'
    return str(value)


def case_name(params: Mapping[str, Any], swept: Sequence[str]) -> str:
    """Return the readable name of a case: its swept values, ``speed_kmh=80,flat_length_mm=60``."""
    return ','.join(f'{name}={value_text(params.get(name))}' for name in swept)


def row_head(cid: str, data: Mapping[str, Any], swept, k: int) -> Dict[str, Any]:
    """Return the first columns of passage ``k``'s row: the case, its status, the swept values."""
    p = data['params']
    row: Dict[str, Any] = {'case_id': cid, 'passage': k,
                           'status': 'failed' if data['error'] is not None else 'ok',
                           'error': data['error'] or '', 'case_name': case_name(p, swept)}
    for name in swept:
        row[name] = p.get(name)
    return row
