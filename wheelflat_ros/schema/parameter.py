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

"""One parameter of the schema: its declaration and the checks of a value against it."""

from dataclasses import dataclass
import math
import re
from typing import Any, Optional, Tuple


NODE_NAME = 'track_sim'
#: A network address: [tcp://|tls://]host:port, host a name, IPv4 or [IPv6].
_ADDRESS = re.compile(r'((tcp|tls)://)?([A-Za-z0-9][A-Za-z0-9.-]{0,252}|\[[0-9A-Fa-f:.]+\])'
                      r':[0-9]{1,5}\Z')
#: The vehicle models built of the four-axle wagon (they share its defaults).
WAGON_MODELS = ('wagon', 'train')


class ParameterError(ValueError):
    """A parameter value, name or file that cannot be accepted.

    The message is one line that names the input and what is allowed.
    """


@dataclass(frozen=True)
class Parameter:
    """One entry of the schema."""

    name: str
    # type: 'float', 'int', 'bool', 'str' (one of choices), 'path', 'address' (a network
    # scheduler's), 'int_list', 'float_list'
    type: str
    default: Any
    unit: str
    description: str
    group: str
    live: bool = True    # may change while the node runs (next passage)
    min: Optional[float] = None
    max: Optional[float] = None
    choices: Optional[Tuple[str, ...]] = None
    exclusive_min: bool = False   # ``min`` itself not allowed
    wagon_default: Any = None     # the default under vehicle_model wagon and train, if other

    def allowed(self) -> str:
        """Describe the allowed values in words, for error messages."""
        if self.type == 'bool':
            return 'true or false'
        if self.type == 'path':
            return "a file path as text ('' for none)"
        if self.type == 'address':
            return "a scheduler address host:port or tcp://host:port ('' for none)"
        if self.choices:
            return 'one of ' + ', '.join(self.choices)
        lo = '(' if self.exclusive_min else '['
        rng = f'{lo}{_fmt(self.min)}, {_fmt(self.max)}]'
        if self.type == 'int_list':
            return f'a list of integers in {rng}'
        if self.type == 'float_list':
            return f'a list of finite numbers in {rng}' + (f' {self.unit}' if self.unit else '')
        kind = 'an integer' if self.type == 'int' else 'a finite number'
        return f'{kind} in {rng}' + (f' {self.unit}' if self.unit else '')

    def validate(self, value: Any) -> Any:
        """Return ``value`` converted to this parameter's type, or raise."""
        where = f'parameter {self.name!r}'
        if self.type == 'bool':
            if isinstance(value, bool):
                return value
            if isinstance(value, str) and value.lower() in ('true', 'false'):
                return value.lower() == 'true'
            raise ParameterError(f'{where}: got {value!r}, allowed {self.allowed()}')
        if self.type == 'path':
            if not isinstance(value, str) or '\0' in value or len(value) > 4096:
                raise ParameterError(f'{where}: allowed {self.allowed()}')
            return value
        if self.type == 'address':
            if not isinstance(value, str) or not (value == '' or _ADDRESS.match(value)):
                raise ParameterError(f'{where}: allowed {self.allowed()}')
            return value
        if self.type == 'str':
            if not isinstance(value, str) or value not in self.choices:
                raise ParameterError(
                    f'{where}: got {value!r}, allowed {self.allowed()}')
            return value
        if self.type in ('int_list', 'float_list'):
            integer = self.type == 'int_list'
            if isinstance(value, str):
                value = _parse_list(value, where, self, int if integer else float)
            if not isinstance(value, (list, tuple)):
                raise ParameterError(
                    f'{where}: got {value!r}, allowed {self.allowed()}')
            out = [self._number(v, where, integer=integer) for v in value]
            if not integer:                 # one entry per axle: order and repeats matter
                return out
            if len(set(out)) != len(out):
                raise ParameterError(f'{where}: got {value!r}, entries must not repeat')
            return sorted(out)
        return self._number(value, where, integer=(self.type == 'int'))

    def default_for(self, vehicle_model: str) -> Any:
        """Return the default under ``vehicle_model`` (a fresh list for a list)."""
        value = self.default
        if vehicle_model in WAGON_MODELS and self.wagon_default is not None:
            value = self.wagon_default
        return list(value) if isinstance(value, list) else value

    def _number(self, value: Any, where: str, integer: bool):
        if isinstance(value, str):
            try:
                value = int(value) if integer else float(value)
            except ValueError:
                raise ParameterError(
                    f'{where}: got {value!r}, allowed {self.allowed()}') from None
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f'{where}: got {value!r}, allowed {self.allowed()}')
        if integer:
            if isinstance(value, float):
                if not value.is_integer():
                    raise ParameterError(
                        f'{where}: got {value!r}, allowed {self.allowed()}')
                value = int(value)
        else:
            value = float(value)
            if not math.isfinite(value):
                raise ParameterError(
                    f'{where}: got {value!r}, allowed {self.allowed()}')
        too_low = self.min is not None and (
            value <= self.min if self.exclusive_min else value < self.min)
        too_high = self.max is not None and value > self.max
        if too_low or too_high:
            raise ParameterError(f'{where}: got {value!r}, allowed {self.allowed()}')
        return value


def _fmt(x: Optional[float]) -> str:
    if x is None:
        return 'inf'
    return f'{x:g}'


def _parse_list(text: str, where: str, p: 'Parameter', kind) -> list:
    """Parse '[a, b, ...]' (brackets optional) into a list of ``kind``."""
    text = text.strip().strip('[]')
    if not text:
        return []
    try:
        return [kind(t) for t in text.split(',')]
    except ValueError:
        raise ParameterError(f'{where}: got {text!r}, allowed {p.allowed()}') from None


def _p(name, type_, default, unit, description, group, live=True, **kw):
    return Parameter(name, type_, default, unit, description, group, live, **kw)
