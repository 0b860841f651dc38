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

"""The schema as ROS parameters: descriptors, conversions and the change gate.

Everything here is generated from :data:`wheelflat_ros.schema.PARAMETERS`;
no default, range or unit is restated.  Values cross the ROS boundary in
two directions: :func:`to_python` turns an rclpy parameter into the plain
value the schema validates, after ROS's own type rules (:func:`type_reason`:
an INTEGER for a float parameter is converted, a STRING never),
:func:`to_ros` turns a validated value into an rclpy parameter of the
declared type.  :class:`ParameterGate` validates a change against the whole
parameter set at once and keeps the accepted set until the solver takes it
at the start of the next passage.
"""

import array
import contextlib
import sys
import threading
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rcl_interfaces.srv import SetParameters, SetParametersAtomically
from rclpy.parameter import Parameter as RosParameter

from .. import schema
from ..schema import ParameterError

#: ROS type of each schema type.
ROS_TYPES = {
    'float': RosParameter.Type.DOUBLE,
    'int': RosParameter.Type.INTEGER,
    'bool': RosParameter.Type.BOOL,
    'str': RosParameter.Type.STRING,
    'path': RosParameter.Type.STRING,
    'address': RosParameter.Type.STRING,
    'int_list': RosParameter.Type.INTEGER_ARRAY,
    'float_list': RosParameter.Type.DOUBLE_ARRAY,
}

#: Parameters that rclpy itself declares or accepts; not the schema's business.
ROS_OWN_PARAMETERS = ('use_sim_time', 'start_type_description_service')


def is_ros_own(name: str) -> bool:
    """Whether ``name`` is a parameter of rclpy itself rather than of the schema."""
    return name in ROS_OWN_PARAMETERS or name.startswith('qos_overrides.')


def descriptor(spec: schema.Parameter) -> ParameterDescriptor:
    """Return the ParameterDescriptor of a schema entry (type, unit, range, read-only)."""
    unit = f' [{spec.unit}]' if spec.unit else ''
    when = ('live: a change takes effect at the start of the next passage' if spec.live
            else 'read-only while the node runs: set it at start-up '
                 '(--params-file or -p)')
    desc = ParameterDescriptor(
        name=spec.name, type=ROS_TYPES[spec.type].value,
        description=f'{spec.description}{unit}',
        additional_constraints=f'allowed: {spec.allowed()}; {when}',
        read_only=not spec.live)
    if spec.type in ('float', 'float_list'):
        # For float_list the range is that of every entry.
        low = -sys.float_info.max if spec.min is None else float(spec.min)
        high = sys.float_info.max if spec.max is None else float(spec.max)
        desc.floating_point_range = [FloatingPointRange(from_value=low, to_value=high,
                                                        step=0.0)]
    elif spec.type in ('int', 'int_list'):
        # For int_list the range is that of every entry.
        low = -2 ** 63 if spec.min is None else int(spec.min)
        high = 2 ** 63 - 1 if spec.max is None else int(spec.max)
        desc.integer_range = [IntegerRange(from_value=low, to_value=high, step=0)]
    return desc


#: ROS types a value of each schema type may arrive as.  ROS's rule: an
#: INTEGER for a DOUBLE is converted (``ros2 param set`` sends ``80`` as an
#: INTEGER), nothing else is; an empty list arrives untyped.
ACCEPTED_TYPES = {
    'float': (RosParameter.Type.DOUBLE, RosParameter.Type.INTEGER),
    'int': (RosParameter.Type.INTEGER,),
    'bool': (RosParameter.Type.BOOL,),
    'str': (RosParameter.Type.STRING,),
    'path': (RosParameter.Type.STRING,),
    'address': (RosParameter.Type.STRING,),
    'int_list': (RosParameter.Type.INTEGER_ARRAY, RosParameter.Type.NOT_SET,
                 RosParameter.Type.BYTE_ARRAY),
    'float_list': (RosParameter.Type.DOUBLE_ARRAY, RosParameter.Type.INTEGER_ARRAY,
                   RosParameter.Type.NOT_SET, RosParameter.Type.BYTE_ARRAY),
}


def type_reason(spec: schema.Parameter, param: RosParameter) -> Optional[str]:
    """Why ``param`` has the wrong ROS type for ``spec`` (None: the type is fine)."""
    kind = param.type_
    if kind in ACCEPTED_TYPES[spec.type] and not (
            kind == RosParameter.Type.BYTE_ARRAY and len(param.value)):
        return None
    declared = ROS_TYPES[spec.type].name
    also = {'float': '; an INTEGER is converted',
            'float_list': '; an INTEGER_ARRAY is converted'}.get(spec.type, '')
    return (f'parameter {spec.name!r}: got {param.value!r} of type {kind.name}, allowed '
            f'{spec.allowed()} (type {declared}{also})')


def to_python(spec: schema.Parameter, param: RosParameter) -> Any:
    """Return the plain Python value of an rclpy parameter, for ``spec.validate``.

    Raises a ParameterError for a value of the wrong ROS type
    (:func:`type_reason`): the schema's own conversions (from text, for the
    offline command) do not apply to ROS parameters.

    ROS has no typed empty array (a YAML ``[]`` arrives as NOT_SET, an empty
    Python list as BYTE_ARRAY), so for an int_list these mean the empty list.
    """
    reason = type_reason(spec, param)
    if reason is not None:
        raise ParameterError(reason)
    value = param.value
    if spec.type in ('int_list', 'float_list'):
        if param.type_ == RosParameter.Type.NOT_SET:
            return []
        if isinstance(value, (array.array, tuple, list, bytes)):
            value = list(value)
        if spec.type == 'float_list' and isinstance(value, list):
            return [float(v) for v in value]      # ROS's rule: integers may be converted
        return value
    if isinstance(value, array.array):
        return list(value)
    return value


def to_ros(spec: schema.Parameter, value: Any) -> RosParameter:
    """Return a validated value as an rclpy parameter of the declared type."""
    kind = ROS_TYPES[spec.type]
    if spec.type == 'float':
        value = float(value)
    elif spec.type == 'int':
        value = int(value)
    elif spec.type == 'int_list':
        value = [int(v) for v in value]
    elif spec.type == 'float_list':
        value = [float(v) for v in value]
    return RosParameter(spec.name, kind, value)


def declaration(spec: schema.Parameter, value: Any) -> Tuple[str, Any, ParameterDescriptor]:
    """Arguments of ``Node.declare_parameter`` for ``spec`` with its start-up value.

    An empty list is declared by type (INTEGER_ARRAY or DOUBLE_ARRAY, no
    value): rclpy would infer BYTE_ARRAY from an empty list.  The node then
    sets the typed empty value (TrackSimNode._declare_parameters).
    """
    if spec.type in ('int_list', 'float_list') and not value:
        return spec.name, ROS_TYPES[spec.type], descriptor(spec)
    return spec.name, to_ros(spec, value).value, descriptor(spec)


def read_only_reason(spec: schema.Parameter) -> str:
    """Why a change of a read-only parameter is refused."""
    return (f'parameter {spec.name!r} is read-only while the node runs (allowed '
            f'{spec.allowed()} at start-up, with --params-file or -p '
            f'{spec.name}:=...)')


def startup_values(resolved: Mapping[str, RosParameter],
                   source: Callable[[str], str] = lambda name: 'parameter override'
                   ) -> Dict[str, Any]:
    """Validate the start-up values of the schema parameters (as rclpy resolved them).

    ``resolved`` holds the value of every schema parameter, from the params
    files and ``-p`` or the default; ``source(name)`` names where a value came
    from, for the message of the ParameterError raised for a value of the
    wrong type, a bad value or an inconsistent combination.  A parameter at
    the quarter model's default follows the chosen vehicle_model
    (schema.resolve).
    """
    raw = {}
    for name, param in resolved.items():
        spec = schema.BY_NAME[name]
        try:
            raw[name] = spec.validate(to_python(spec, param))
        except ParameterError as exc:
            raise ParameterError(f'{source(name)}: {exc}') from None
    try:
        return schema.resolve(raw)
    except ParameterError as exc:
        where = ', '.join(dict.fromkeys(source(n) for n in culprits(raw))) or 'parameters'
        raise ParameterError(f'{where}: {exc}') from None


def culprits(values: Mapping[str, Any]) -> List[str]:
    """Names of an inconsistent set whose default alone would make it consistent.

    These are the values to blame (and whose source to name) for a
    cross-parameter rule that fails; empty when no single one is to blame.
    """
    defaults = schema.defaults()
    found = []
    for name, value in values.items():
        if value == defaults[name]:
            continue
        try:
            schema.resolve({n: v for n, v in values.items() if n != name})
        except ParameterError:
            continue
        found.append(name)
    return found


class Refusal(RosParameter):
    """A refused change on its way from the pre-set to the on-set callback.

    rclpy runs its own descriptor checks (read-only, type, range) between
    the pre-set callback and the on-set callbacks, with reasons that do not
    say what is allowed.  The pre-set callback therefore checks a change
    against the schema first and, when it refuses it, hands rclpy this
    stand-in instead: a live parameter at its current value (which passes
    rclpy's checks), carrying the schema's reason, which the on-set callback
    returns.  It is never applied: the on-set callback refuses it.
    """

    def __init__(self, stand_in: RosParameter, reason: str):
        super().__init__(stand_in.name, stand_in.type_, stand_in.value)
        self.reason = reason


class ParameterGate:
    """Check parameter changes and hold the accepted set for the next passage.

    ``check`` is what the set-parameters services run first: it refuses
    unknown names, read-only parameters, wrong types, NaN and out-of-range
    values with the schema's one-line reason (which names the allowed
    range), and checks the resulting full set with :func:`schema.resolve`.
    ``commit`` stores an accepted set; ``take`` hands it to the solver once.
    """

    def __init__(self, values: Mapping[str, Any]):
        self._lock = threading.Lock()
        self._pending = dict(values)
        self._version = 0
        self._taken = 0

    def check(self, params: Sequence[RosParameter]
              ) -> Tuple[Optional[List[RosParameter]], Optional[Dict[str, Any]], str]:
        """Validate a change of ``params`` (all at once) on the accepted set.

        Returns (the parameters converted to their declared ROS types, the
        new full set, '') or (None, None, reason).  Parameters rclpy owns
        (use_sim_time, ...) pass through unchanged.
        """
        updates = {}
        converted = []
        for param in params:
            if is_ros_own(param.name):
                converted.append(param)
                continue
            spec = schema.BY_NAME.get(param.name)
            if spec is None:
                return None, None, (f'{schema.unknown_parameter(param.name)}; '
                                    f'{schema.TABLE_HINT}')
            if not spec.live:
                return None, None, read_only_reason(spec)
            try:
                # ROS's type rules, then the schema's (which refuses NaN and
                # infinities for every type).
                updates[spec.name] = spec.validate(to_python(spec, param))
            except ParameterError as exc:
                return None, None, str(exc)
            converted.append(to_ros(spec, updates[spec.name]))
        with self._lock:
            base = dict(self._pending)
        try:
            values = schema.resolve(updates, base=base)
        except ParameterError as exc:
            return None, None, str(exc)
        return converted, values, ''

    def commit(self, values: Mapping[str, Any]) -> List[str]:
        """Store an accepted full set; returns the names that changed."""
        with self._lock:
            names = schema.changed(self._pending, values)
            if names:
                self._pending = dict(values)
                self._version += 1
            return names

    def has_news(self) -> bool:
        """Whether a set was accepted since the last :meth:`take`."""
        with self._lock:
            return self._version != self._taken

    def take(self) -> Optional[Dict[str, Any]]:
        """Return the accepted set if it changed since the last call, else None."""
        with self._lock:
            if self._version == self._taken:
                return None
            self._taken = self._version
            return dict(self._pending)


def malformed_reason(message) -> Optional[str]:
    """Why a ``rcl_interfaces/msg/Parameter`` of a request cannot be read (None: it can).

    Any DDS peer may send a ParameterValue whose ``type`` is no ROS
    parameter type; rclpy's own services would raise on it (and end the
    node's executor) before any callback of the node sees it.
    """
    try:
        RosParameter.Type(message.value.type)
    except ValueError:
        allowed = ', '.join(f'{t.value} {t.name}' for t in RosParameter.Type)
        return (f'parameter {message.name!r}: ParameterValue.type {message.value.type} is no '
                f'ROS parameter type (allowed: {allowed})')
    return None


#: How many accepted changes one log line names before it counts the rest.
NAMED_IN_LOG = 8


class AcceptedLog:
    """The node's log line of accepted parameter changes: one per request.

    The on-set callback :meth:`add` s what a change accepted.  Outside a
    request of the parameter services (a change made in the node's own
    process) the line is logged at once; within one (:meth:`request`, which
    the guarded services hold around their work) the changes are gathered
    and logged in one line when the request ends: a request that sets 2000
    parameters one by one logs one line, not 2000.
    """

    def __init__(self, logger):
        self._logger = logger
        self._depth = 0
        self._changes: Dict[str, Any] = {}
        self._requests = 0

    def add(self, names: Sequence[str], values: Mapping[str, Any]) -> None:
        """Take the names an accepted change changed, with the new full set."""
        for name in names:
            self._changes.pop(name, None)          # the latest value, in the latest place
            self._changes[name] = values[name]
        self._requests += 1
        if self._depth == 0:
            self.flush()

    def flush(self) -> None:
        """Log the gathered changes in one line (nothing if there are none)."""
        if not self._changes:
            return
        changes, count = list(self._changes.items()), self._requests
        self._changes, self._requests = {}, 0
        named = ', '.join(f'{n} = {v!r}' for n, v in changes[:NAMED_IN_LOG])
        more = len(changes) - NAMED_IN_LOG
        if more > 0:
            named += f' and {more} more'
        sets = f' ({count} changes in one request)' if count > 1 else ''
        self._logger.info(f'accepted {named}{sets}; takes effect at the start of the next '
                          'passage')

    @contextlib.contextmanager
    def request(self):
        """Gather the changes of one service request; log them in one line at its end."""
        self._depth += 1
        try:
            yield
        finally:
            self._depth -= 1
            if self._depth == 0:
                self.flush()


def guard_parameter_services(node, log: Optional[AcceptedLog] = None) -> None:
    """Make the node's set-parameters services refuse malformed requests.

    rclpy's SetParameters and SetParametersAtomically services convert
    every parameter of a request before validating it, and a ParameterValue
    of an unknown type raises there: the exception leaves the executor's
    spin and ends the node.  Each callback is wrapped (``Service.callback``
    is public) so that such a parameter gets a refusal naming it, and the
    well-formed ones of a SetParameters request are answered by rclpy's own
    callback as before; an atomic request with a malformed parameter is
    refused whole.
    """
    gather = log.request if log is not None else contextlib.nullcontext
    for service in node.services:
        if service.srv_type is SetParameters:
            service.callback = _guarded_set(service.callback, gather)
        elif service.srv_type is SetParametersAtomically:
            service.callback = _guarded_set_atomically(service.callback, gather)


def _guarded_set(callback, gather):
    def set_parameters(request, response):
        with gather():
            for message in request.parameters:
                reason = malformed_reason(message)
                if reason is not None:
                    response.results.append(SetParametersResult(successful=False,
                                                                reason=reason))
                    continue
                one = callback(SetParameters.Request(parameters=[message]),
                               SetParameters.Response())
                response.results.extend(one.results)
        return response
    return set_parameters


def _guarded_set_atomically(callback, gather):
    def set_parameters_atomically(request, response):
        for message in request.parameters:
            reason = malformed_reason(message)
            if reason is not None:
                response.result = SetParametersResult(successful=False, reason=reason)
                return response
        with gather():
            return callback(request, response)
    return set_parameters_atomically
