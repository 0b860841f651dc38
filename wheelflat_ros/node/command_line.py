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

"""The adapter for what rclpy has no public API for: the command line's overrides.

rclpy resolves the value of every parameter the node declares from the
params files and ``-p`` rules rcl matched to it (the node reads them that
way), but it has no public call that lists *which* names those sources give
this node, or where each came from.  The node needs that for two things
only: to refuse a name the schema does not know (``sped_kmh`` in a file),
and to name the source of a bad value in its one-line error.

This module is that adapter, and the only place that reads ``--ros-args``:

* :func:`check` refuses, in words, the rule forms rcl would refuse with a
  message ending in "Error: error not set" (``-p name:=``, ``-r foo``);
* :func:`check_params_file` reads a params file with rclpy's public loader
  (:func:`rclpy.parameter.parameter_dict_from_yaml_file`);
* :func:`sources` lists the names the command line gives a node and where
  each comes from, with rcl's precedence (files in order, then ``-p``) and
  rcl's node-key matching (``/**``, ``*``, a relative key without a
  namespace).

``test/test_node_process.py`` compares :func:`sources` with what rcl itself
matched to a node for a range of command lines, so that a change of rcl's
rules fails a test instead of silently missing a name.
"""

import re
from typing import Dict, List, Optional, Sequence, Tuple

from rclpy.parameter import parameter_dict_from_yaml_file

from ..schema import ParameterError, read_yaml_file

#: Flags of ``--ros-args`` that take one argument.
_WITH_ARGUMENT = ('-p', '--param', '-r', '--remap', '--params-file', '--log-level',
                  '-e', '--enclave', '--log-config-file')
_RULE_FORM = {
    'param': 'expected -p name:=value (the value in YAML, e.g. -p speed_kmh:=80.0)',
    'remap': 'expected -r from:=to (e.g. -r __ns:=/site_a or -r /clock:=/site_a/clock)',
}


def ros_arguments(argv: Sequence[str]) -> List[str]:
    """Return the tokens inside the ``--ros-args`` sections of a command line."""
    out = []
    inside = False
    for token in argv:
        if token == '--ros-args':
            inside = True
        elif token == '--' and inside:
            inside = False
        elif inside:
            out.append(token)
    return out


def _pairs(argv: Sequence[str]) -> List[Tuple[str, Optional[str]]]:
    """(flag, argument) of every flag of the ``--ros-args`` sections (argument None: missing)."""
    args = ros_arguments(argv)
    out = []
    i = 0
    while i < len(args):
        token = args[i]
        if token in _WITH_ARGUMENT:
            out.append((token, args[i + 1] if i + 1 < len(args) else None))
            i += 2
        else:
            out.append((token, None))
            i += 1
    return out


def check(argv: Sequence[str]) -> None:
    """Raise a ParameterError (one line, in words) for a rule rcl cannot parse.

    Covers the forms whose rcl message says nothing useful: a flag without
    its argument, a ``-p`` or ``-r`` rule without ``:=`` or with nothing on
    one side of it.  rcl checks the rest (the names' syntax) itself.
    """
    for flag, argument in _pairs(argv):
        if flag not in _WITH_ARGUMENT:
            continue
        kind = 'param' if flag in ('-p', '--param') else 'remap' \
            if flag in ('-r', '--remap') else None
        if argument is None:
            what = _RULE_FORM[kind] if kind else 'expected an argument after it'
            raise ParameterError(f'{flag!r} at the end of the command line: {what}')
        if kind is None:
            continue
        rule = f'{flag} {argument}'
        name, sep, value = argument.partition(':=')
        if not sep:
            raise ParameterError(f"{rule!r}: no ':=' in the rule; {_RULE_FORM[kind]}")
        if not name.strip():
            raise ParameterError(f"{rule!r}: nothing before ':='; {_RULE_FORM[kind]}")
        if not value.strip():
            raise ParameterError(f"{rule!r}: nothing after ':='; {_RULE_FORM[kind]}")


def params_files(argv: Sequence[str]) -> List[str]:
    """Return the ``--params-file`` paths of a command line, in order."""
    return [arg for flag, arg in _pairs(argv) if flag == '--params-file' and arg]


def param_rules(argv: Sequence[str]) -> Dict[str, str]:
    """Return ``{name: '-p name:=value'}`` of a command line (the last rule wins)."""
    rules = {}
    for flag, arg in _pairs(argv):
        if flag in ('-p', '--param') and arg and ':=' in arg:
            name = arg.split(':=', 1)[0]
            # a rule may name its node, as a params file key does:
            # -p track_sim:speed_kmh:=80, -p /site_a/track_sim:speed_kmh:=80
            rules[name] = f'-p {arg}'
    return rules


def check_params_file(path: str) -> Dict[str, Dict]:
    """Read a params file with rclpy's loader; ``{node key: {name: value}}``.

    Raises a ParameterError naming the file and what is wrong: missing or
    unreadable, not UTF-8, not YAML, empty (or only comments), not a
    mapping of node keys each with ``ros__parameters``.
    """
    where = f'params file {path!r}'
    layout = ("expected a node key ('/**:' or 'track_sim:') holding 'ros__parameters:' "
              'with the parameters')
    data = read_yaml_file(path, layout)
    if not isinstance(data, dict) or not data:
        raise ParameterError(f'{where}: not a mapping of node keys; {layout}')
    nodes = {}
    for key, body in data.items():
        if not isinstance(body, dict) or not isinstance(body.get('ros__parameters'), dict):
            raise ParameterError(f"{where}: node key {key!r} has no 'ros__parameters' "
                                 f'mapping; {layout}')
        try:
            loaded = parameter_dict_from_yaml_file(path, target_nodes=[key])
        except (RuntimeError, ValueError, TypeError) as exc:
            raise ParameterError(f'{where}: {" ".join(str(exc).split())}') from None
        nodes[key] = loaded
    return nodes


def key_applies(key: str, fully_qualified_name: str) -> bool:
    """Whether rcl applies the params file node key ``key`` to a node.

    rcl's rules: a key is a node's fully qualified name, in which ``*``
    stands for one name token and ``**`` for any number of them; a key
    without a leading ``/`` is taken as absolute (so ``track_sim`` matches
    only a node without a namespace).
    """
    tokens = str(key).strip('/').split('/')
    pattern = ''
    for token in tokens:
        if token == '**':
            pattern += r'(?:/[^/]+)*'
        elif token == '*':
            pattern += r'/[^/]+'
        else:
            pattern += '/' + re.escape(token)
    return re.fullmatch(pattern, fully_qualified_name) is not None


def sources(argv: Sequence[str], fully_qualified_name: str) -> Dict[str, str]:
    """Return ``{parameter name: where it comes from}`` for the node's overrides.

    In rcl's order: every params file that applies (a later file wins),
    then the ``-p`` rules.  Params files are read with
    :func:`check_params_file` (which raises for a malformed one).
    """
    out: Dict[str, str] = {}
    for path in params_files(argv):
        for key, params in check_params_file(path).items():
            if key_applies(key, fully_qualified_name):
                for name in params:
                    out[name] = f'params file {path!r}'
    for name, rule in param_rules(argv).items():
        node, sep, bare = name.rpartition(':')
        if not sep:
            out[name] = rule
        elif key_applies(node, fully_qualified_name):
            out[bare] = rule
    return out
