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

"""Structure the project keeps: short modules and functions, a physics core without ROS.

These guard the layout that docs and README describe; each fails on a
concrete violation and names it.  The limits are principles, not today's
maxima: a module that outgrows its limit is cut where it has a seam.
"""

import ast
import pathlib

PACKAGE = pathlib.Path(__file__).resolve().parents[1] / 'wheelflat_ros'
#: no module of the package is longer (lines) ...
MAX_MODULE_LINES = 600
#: ... but these, whose length is a table (the schema's parameters)
LONG_MODULES = {'schema/table.py'}
#: no function of the package is longer (lines, docstring included)
MAX_FUNCTION_LINES = 100


def _functions(path):
    tree = ast.parse(path.read_text(encoding='utf-8'))
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            yield node.name, node.end_lineno - node.lineno + 1


def test_no_module_of_the_package_is_long():
    long = []
    for path in sorted(PACKAGE.rglob('*.py')):
        name = path.relative_to(PACKAGE).as_posix()
        n = len(path.read_text(encoding='utf-8').splitlines())
        if n > MAX_MODULE_LINES and name not in LONG_MODULES:
            long.append(f'{name} ({n} lines)')
    assert not long, long


def test_no_function_of_the_package_is_long():
    long = [f'{p.relative_to(PACKAGE)}:{name} ({n} lines)'
            for p in sorted(PACKAGE.rglob('*.py')) for name, n in _functions(p)
            if n > MAX_FUNCTION_LINES]
    assert not long, long


def test_the_physics_core_imports_nothing_from_ros():
    ros = ('rclpy', 'rcl_interfaces', 'std_msgs', 'sensor_msgs', 'geometry_msgs',
           'rosgraph_msgs', 'diagnostic_msgs', 'builtin_interfaces')
    found = []
    for folder in ('model', 'solver', 'analysis', 'sweep', 'compute'):
        for path in (PACKAGE / folder).rglob('*.py'):
            for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
                names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                         else [node.module or ''] if isinstance(node, ast.ImportFrom) else [])
                found += [f'{path.relative_to(PACKAGE)}: {n}' for n in names
                          if n.split('.')[0] in ros]
    assert not found, found
