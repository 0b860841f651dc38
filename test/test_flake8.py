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

"""Code style: flake8 through ament_flake8, as ROS 2 packages check it.

ament_flake8 always uses its own bundled configuration (max-line-length 99,
the ROS 2 ignore list, and the google import order when the
flake8-import-order plugin is installed); the [flake8] section of setup.cfg
is only for running flake8 by hand.
"""

import os

from ament_flake8.main import main_with_errors
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# Build outputs and run results are not source; ament_flake8 itself already
# skips folders starting with '.' or '_' (.venv, __pycache__).
EXCLUDE = ['build', 'install', 'log', 'results', 'build-colcon']


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8(monkeypatch):
    monkeypatch.chdir(ROOT)
    rc, errors = main_with_errors(argv=['--exclude', *EXCLUDE])
    assert rc == 0, \
        'Found %d code style errors / warnings:\n' % len(errors) + \
        '\n'.join(errors)
