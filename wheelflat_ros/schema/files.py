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

"""Parameter files: reading a ROS parameters file, writing one, the Markdown table.

Writing covers the project's config/params.yaml, a user's copy and the
params.yaml of a run.
"""

from typing import Any, Dict, Mapping, Optional, Sequence

import yaml

from .parameter import NODE_NAME, Parameter, ParameterError
from .table import BY_NAME, PARAMETERS
from .checks import unknown_parameter


def read_yaml_file(path: str, expected: str) -> Any:
    """Read a YAML file; raise a one-line ParameterError naming it if it cannot be used.

    Missing or unreadable, not UTF-8, not YAML (with the line), or empty
    (nothing or only comments: a mistake, not "the defaults"); ``expected``
    says what the file should hold.
    """
    try:
        with open(path, encoding='utf-8') as stream:
            data = yaml.safe_load(stream)
    except OSError as exc:
        raise ParameterError(f'params file {path!r}: {exc.strerror}') from None
    except UnicodeDecodeError:
        raise ParameterError(f'params file {path!r}: not UTF-8 text') from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        where = f' at line {mark.line + 1}' if mark is not None else ''
        raise ParameterError(f'params file {path!r}: not valid YAML{where}') from None
    if data is None:
        raise ParameterError(f'params file {path!r}: empty (no parameters, only comments '
                             f'or nothing); {expected}')
    return data


def load_params_file(path: str) -> Dict[str, Any]:
    """Read a parameters file: the ROS layout or a flat mapping.

    Accepts ``{track_sim: {ros__parameters: {...}}}``, the wildcard ``/**``
    node key, or a plain ``{name: value}`` mapping.  Returns the raw mapping
    (validate it with :func:`resolve`).  A missing, unreadable or malformed
    file, an empty one (nothing or only comments) and an unknown name raise
    a ParameterError naming the file.
    """
    data = read_yaml_file(path, "expected name: value lines, or a node key ('/**:' or "
                                "'track_sim:') holding 'ros__parameters:'")
    if not isinstance(data, dict):
        raise ParameterError(f'params file {path!r}: expected a mapping of parameters')
    for key in (NODE_NAME, '/' + NODE_NAME, '/**'):
        node = data.get(key)
        if isinstance(node, dict) and 'ros__parameters' in node:
            data = node['ros__parameters']
            if not data:
                raise ParameterError(f'params file {path!r}: no parameters under {key!r} '
                                     "'ros__parameters:'; expected name: value lines")
            break
    if not isinstance(data, dict):
        raise ParameterError(f'params file {path!r}: ros__parameters must be a mapping')
    if not data:
        raise ParameterError(f'params file {path!r}: empty mapping, no parameters')
    for name in data:
        if name not in BY_NAME:
            raise ParameterError(f'params file {path!r}: {unknown_parameter(name)}')
    return dict(data)


#: The head of config/params.yaml, the project's generated file (`make params`).
PROJECT_YAML_HEAD = (
    '# Generated from wheelflat_ros/schema/table.py by `make params`.',
    '# Do not edit by hand: change the schema and regenerate.')


#: The head of the parameters file ``wheelflat-sim params`` prints for a user.
USER_YAML_HEAD = (
    f'# Parameters of the {NODE_NAME} node with their defaults (`wheelflat-sim params`).',
    '# Keep the lines you change, delete the others (they keep their defaults), and pass',
    f'# the file as `{NODE_NAME} --ros-args --params-file FILE` or',
    '# `wheelflat-sim run --params FILE`.  The table: docs/PARAMETERS.md.')


def to_yaml(parameters: Optional[Sequence[Parameter]] = None, project: bool = False) -> str:
    """Render defaults as a ROS parameters file: ``parameters`` (all if None).

    ``project`` gives config/params.yaml's head (a generated file of the
    project); else the head is for a user's copy.
    """
    head = PROJECT_YAML_HEAD if project else USER_YAML_HEAD
    lines = [*head, f'# Keyed /** so that it applies to {NODE_NAME} in any namespace.',
             '/**:', '  ros__parameters:']
    group = None
    for p in PARAMETERS if parameters is None else parameters:
        if p.group != group:
            group = p.group
            lines.append(f'    # -- {group}')
        unit = f' [{p.unit}]' if p.unit else ''
        lines.append(f'    # {p.description}{unit}')
        if p.wagon_default is not None:
            lines.append(f"    # (vehicle_model wagon: {_yaml_value(p, 'wagon')})")
        lines.append(f'    {p.name}: {_yaml_value(p)}')
    return '\n'.join(lines) + '\n'


def params_yaml(params: Mapping[str, Any], origin: str = 'a wheelflat-sim run') -> str:
    """Render resolved parameters as a ROS parameters file of the node.

    What ``wheelflat-sim run``, ``record``, ``record-live`` and a sweep's
    case write as params.yaml (``origin`` says whose they are):
    :func:`load_params_file` reads it back.
    """
    head = (f'# The resolved parameters of {origin}: a ROS parameters file of\n'
            f'# the {NODE_NAME} node, and a valid `wheelflat-sim run --params`.\n')
    body = {NODE_NAME: {'ros__parameters': dict(params)}}
    return head + yaml.safe_dump(body, sort_keys=False, default_flow_style=None)


def _yaml_value(p: Parameter, vehicle_model: str = 'quarter') -> str:
    """Return the default of ``p`` under ``vehicle_model`` as YAML text."""
    value = p.default_for(vehicle_model)
    if p.type == 'bool':
        return 'true' if value else 'false'
    if p.type in ('str', 'path', 'address'):
        return f"'{value}'"
    if p.type == 'int_list':
        return '[' + ', '.join(str(v) for v in value) + ']'
    if p.type == 'float_list':
        return '[' + ', '.join(_yaml_float(v) for v in value) + ']'
    if p.type == 'float':
        return _yaml_float(value)
    return str(value)


def _yaml_float(value: float) -> str:
    text = repr(float(value))
    if 'e' in text and '.' not in text:     # YAML 1.1 floats need a '.'
        mantissa, exponent = text.split('e')
        text = f'{mantissa}.0e{exponent}'
    return text


def to_markdown_table(parameters: Optional[Sequence[Parameter]] = None) -> str:
    """Render the schema (or ``parameters``) as the parameter table of docs/PARAMETERS.md."""
    rows = ['| name | type | unit | default | allowed | live | meaning |',
            '| --- | --- | --- | --- | --- | --- | --- |']
    for p in PARAMETERS if parameters is None else parameters:
        allowed = p.allowed().replace('|', '\\|')
        default = f'`{_yaml_value(p)}`'
        if p.wagon_default is not None:
            default += f" (wagon: `{_yaml_value(p, 'wagon')}`)"
        rows.append(f'| `{p.name}` | {p.type} | {p.unit} | {default} | '
                    f"{allowed} | {'yes' if p.live else 'no'} | {p.description} |")
    return '\n'.join(rows) + '\n'
