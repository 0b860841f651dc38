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

"""Build wheelflat_ros with colcon in a throw-away workspace.

Copies the package (this repository, less .venv, results and build outputs)
into WORKSPACE/src/wheelflat_ros and runs ``colcon build`` there with the
interpreter running this script, so the .venv's colcon and setuptools are
used and no sourced ROS is needed.  Used by ``make colcon`` and by
test/test_packaging.py.
"""

import argparse
import os
import shutil
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGE = 'wheelflat_ros'
IGNORE = shutil.ignore_patterns(
    '.git', '.venv', 'venv', 'results', 'build', 'install', 'log', 'build-colcon',
    '__pycache__', '*.egg-info', '.pytest_cache', '.ruff_cache', '*.pyc')


def copy_source(workspace: str) -> str:
    """Copy the package source into ``workspace``/src; return its path."""
    dest = os.path.join(workspace, 'src', PACKAGE)
    if os.path.isdir(dest):
        shutil.rmtree(dest)
    shutil.copytree(ROOT, dest, ignore=IGNORE, symlinks=True)
    return dest


def colcon_build(workspace: str, extra=()) -> subprocess.CompletedProcess:
    """Copy the source and run colcon build in ``workspace``; return the result."""
    workspace = os.path.abspath(workspace)
    os.makedirs(workspace, exist_ok=True)
    copy_source(workspace)
    cmd = [sys.executable, '-m', 'colcon', '--log-base', 'log', 'build',
           '--base-paths', 'src', '--build-base', 'build', '--install-base', 'install',
           '--event-handlers', 'console_direct+', *extra]
    return subprocess.run(cmd, cwd=workspace, stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, text=True)


def main(argv=None) -> int:
    """Build into the workspace given on the command line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('workspace', help='workspace folder (created if missing)')
    parser.add_argument('colcon_args', nargs='*', help='more arguments for colcon build')
    args = parser.parse_args(argv)
    result = colcon_build(args.workspace, args.colcon_args)
    print(result.stdout, end='')
    if result.returncode == 0:
        install = os.path.join(os.path.abspath(args.workspace), 'install', PACKAGE)
        print(f'installed into {install}')
    return result.returncode


if __name__ == '__main__':
    sys.exit(main())
