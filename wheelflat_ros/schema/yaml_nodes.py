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

"""A YAML file read node by node, each error naming the file and the line.

The readers of the train file (``consist``) and of the timetable
(``timetable``) compose a file into YAML nodes and check each node
themselves, so that an error can name the line it comes from (YAML's
marks).  A :class:`Source` is one file being read by one reader: its errors
all start ``<where>: file '<path>' line N:``, where ``where`` names the
reader's parameter (``parameter 'train_file'``).  The messages never quote
the file's values, only its keys when they are plain names.
"""

from dataclasses import dataclass
import difflib
import math
import os
import re
import stat
from typing import Any, Dict, Tuple

import yaml

from .parameter import ParameterError

#: The largest file read [bytes].
MAX_FILE_BYTES = 1 << 20

_NAME = re.compile(r'[A-Za-z_][A-Za-z0-9_]{0,39}\Z')

#: A mapping node's entries by key: (key node, value node).
Entries = Dict[str, Tuple[yaml.Node, yaml.Node]]


@dataclass(frozen=True)
class Source:
    """One YAML file being read: the reader's parameter (``where``) and the file's path."""

    where: str          # "parameter 'train_file'": the start of every error
    path: str

    def error(self, problem: str, line: Any = None) -> ParameterError:
        """Return the error ``where: file 'path'[ line N]: problem``."""
        at = '' if line is None else f' line {line}'
        return ParameterError(f'{self.where}: file {self.path!r}{at}: {problem}')

    def bad(self, node: Any, problem: str) -> ParameterError:
        """Return the error for ``node`` (a YAML node, or a line number)."""
        line = node if isinstance(node, int) else node.start_mark.line + 1
        return self.error(problem, line)

    def compose(self, document: str, empty: str,
                max_bytes: int = MAX_FILE_BYTES) -> yaml.Node:
        """Return the file's YAML node tree, or raise naming the file (and the line).

        ``document`` and ``empty`` say what the file should hold, in the
        error of a file that is not YAML ("one YAML document with
        <document> is expected") and of an empty one ("expected <empty>").
        """
        try:
            info = os.stat(self.path)
            if not stat.S_ISREG(info.st_mode):
                raise self.error('not a regular file')
            with open(self.path, 'rb') as stream:
                data = stream.read(max_bytes + 1)
        except OSError as exc:
            raise self.error(exc.strerror or type(exc).__name__) from None
        if len(data) > max_bytes:
            raise self.error(f'larger than {max_bytes // 2 ** 20} MB, refused')
        try:
            text = data.decode('utf-8')
        except UnicodeDecodeError as exc:
            raise self.bad(data.count(b'\n', 0, exc.start) + 1, 'not UTF-8 text') from None
        try:
            root = yaml.compose(text, Loader=yaml.SafeLoader)
        except yaml.YAMLError as exc:
            mark = getattr(exc, 'problem_mark', None)
            line = mark.line + 1 if mark is not None else None
            raise self.error(f'not valid YAML (one YAML document with {document} is '
                             'expected)', line) from None
        if root is None:
            raise self.error(f'empty (nothing or only comments); expected {empty}')
        return root

    def mapping(self, node: yaml.Node, what: str, allowed: Tuple[str, ...]) -> Entries:
        """Return a mapping node's entries by key (key node, value node), keys checked."""
        if not isinstance(node, yaml.MappingNode):
            raise self.bad(node, f"{what} must be a mapping of {', '.join(allowed)}")
        out: Entries = {}
        for key_node, value_node in node.value:
            key = key_node.value if isinstance(key_node, yaml.ScalarNode) else None
            if key not in allowed:
                raise self.bad(key_node, f'{what}: {unknown(key, allowed)}')
            if key in out:
                raise self.bad(key_node, f'{what}: key {key!r} given twice')
            out[key] = (key_node, value_node)
        return out

    def number(self, node: yaml.Node, key: str, lo: float, hi: float,
               exclusive_lo: bool = False, integer: bool = False) -> Any:
        """Return a number in [lo, hi] ((lo, hi] if exclusive_lo); the message never quotes it."""
        bracket = '(' if exclusive_lo else '['
        kind = 'an integer' if integer else 'a finite number'
        bound = (lambda x: str(int(x))) if integer else (lambda x: f'{x:g}')
        allowed = f'{key}: allowed {kind} in {bracket}{bound(lo)}, {bound(hi)}]'
        value = scalar(node)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.bad(node, f'{allowed}, not a number here')
        if integer and not (isinstance(value, int) or float(value).is_integer()):
            raise self.bad(node, f'{allowed}, not an integer here')
        if not math.isfinite(value):
            raise self.bad(node, f'{allowed}, not finite here (NaN or infinity)')
        if value < lo or value > hi or (exclusive_lo and value == lo):
            raise self.bad(node, f'{allowed}, out of range here')
        return int(value) if integer else float(value)

    def choice(self, node: yaml.Node, key: str, choices: Tuple[str, ...]) -> str:
        """Return a scalar that is one of ``choices``; the message names them, not the value."""
        value = scalar(node)
        if not isinstance(value, str) or value not in choices:
            raise self.bad(node, f"{key}: allowed {', '.join(choices)}")
        return value


def unknown(key: Any, allowed: Tuple[str, ...]) -> str:
    """Return "unknown key 'x' (did you mean y?)", naming the key only if it is a plain name."""
    if not isinstance(key, str) or not _NAME.match(key):
        return f"a key that is not one of {', '.join(allowed)}"
    near = difflib.get_close_matches(key, allowed, n=1)
    hint = f' (did you mean {near[0]}?)' if near else f"; allowed {', '.join(allowed)}"
    return f'unknown key {key!r}{hint}'


def scalar(node: yaml.Node) -> Any:
    """Return a scalar node's value as YAML's safe loader types it (None if not a scalar)."""
    if not isinstance(node, yaml.ScalarNode):
        return None
    return yaml.SafeLoader('').construct_object(node)
