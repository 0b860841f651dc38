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

"""Packaging: a colcon build, package.xml, and where dependencies are declared."""

import ast
import configparser
import glob
import importlib.metadata
import importlib.util
import os
import re
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGE = 'wheelflat_ros'

# ROS packages the node needs at run time (rosdep keys = import names).
NODE_ROS_DEPENDS = {'rclpy', 'geometry_msgs', 'sensor_msgs', 'diagnostic_msgs',
                    'rosgraph_msgs'}
# Third-party Python imports: rosdep key in package.xml, name in requirements.txt.
PYTHON_DEPENDS = {
    'numpy': ('python3-numpy', 'numpy'),
    'scipy': ('python3-scipy', 'scipy'),
    'yaml': ('python3-yaml', 'PyYAML'),
    'matplotlib': ('python3-matplotlib', 'matplotlib'),
    'numba': ('python3-numba', 'numba'),
    # numba's own compiler back end (solver/fpenv.py writes an intrinsic with
    # it): apt's python3-numba depends on python3-llvmlite; pip pins it apart
    'llvmlite': ('python3-numba', 'llvmlite'),
    'tqdm': ('python3-tqdm', 'tqdm'),
    # wheelflat-sim monitor's terminal view (wheelflat_ros/node/monitor.py)
    'rich': ('python3-rich', 'rich'),
    'rosbags': ('python3-rosbags', 'rosbags'),
    'mcap': ('python3-mcap', 'mcap'),
    # wheelflat_ros/sweep/: parameter sweeps on Dask, their table in Parquet
    'dask': ('python3-dask', 'dask'),
    'distributed': ('python3-distributed', 'distributed'),
    'pyarrow': ('python3-pyarrow', 'pyarrow'),
    # wheelflat-sim score (wheelflat_ros/analysis/scoring.py): the tables, the ROC curve
    'pandas': ('python3-pandas', 'pandas'),
    'sklearn': ('python3-sklearn', 'scikit-learn'),
    # wheelflat-sim view (wheelflat_ros/node/foxglove_bridge.py): the Foxglove SDK's server
    'foxglove': ('python3-foxglove-sdk', 'foxglove-sdk'),
}


def read(*parts):
    with open(os.path.join(ROOT, *parts), encoding='utf-8') as stream:
        return stream.read()


def package_xml():
    return ET.parse(os.path.join(ROOT, 'package.xml')).getroot()


def depends(kind):
    return {e.text.strip() for e in package_xml().findall(kind)}


def setup_version():
    match = re.search(r"""\bversion=['"]([^'"]+)['"]""", read('setup.py'))
    assert match, 'no version=... in setup.py'
    return match.group(1)


def is_ros_module(name):
    return (name in ('rclpy', 'launch', 'launch_ros', 'ament_index_python')
            or name.endswith(('_msgs', '_srvs', '_interfaces')))


def imported_modules(folder):
    """Top-level modules imported by the .py files under ``folder``."""
    found = {}
    for path in glob.glob(os.path.join(ROOT, folder, '**', '*.py'), recursive=True):
        try:
            tree = ast.parse(read(path), filename=path)
        except SyntaxError:
            continue        # reported by the flake8 test
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                found.setdefault(name.split('.')[0], os.path.relpath(path, ROOT))
    return found


# -- colcon ------------------------------------------------------------------

def test_colcon_build(tmp_path):
    """Colcon installs the scripts where `ros2 run` looks, and the share files."""
    pytest.importorskip('colcon_core', reason='colcon is installed by requirements.txt')
    result = subprocess.run(
        [sys.executable, os.path.join(ROOT, 'tools', 'colcon_build.py'), str(tmp_path)],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=600)
    assert result.returncode == 0, 'colcon build failed:\n' + result.stdout[-5000:]
    prefix = tmp_path / 'install' / PACKAGE
    for script in ('track_sim', 'wheelflat-sim'):
        path = prefix / 'lib' / PACKAGE / script
        assert path.is_file(), f'{path} missing; colcon output:\n{result.stdout[-3000:]}'
        assert os.access(path, os.X_OK), f'{path} is not executable'
    share = prefix / 'share' / PACKAGE
    assert (share / 'package.xml').is_file()
    assert (share / 'config' / 'params.yaml').read_text() == read('config', 'params.yaml')
    for folder in ('trains', 'timetables', 'foxglove'):    # the examples; the Foxglove layout
        shipped = sorted(os.listdir(os.path.join(ROOT, 'config', folder)))
        assert shipped and sorted(os.listdir(share / 'config' / folder)) == shipped
    assert (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages'
            / PACKAGE).is_file()
    for launch_file in glob.glob(os.path.join(ROOT, 'launch', '*.launch.py')):
        assert (share / 'launch' / os.path.basename(launch_file)).is_file()
    installed = glob.glob(str(prefix / 'lib' / 'python3*' / 'site-packages' / PACKAGE
                              / 'schema' / 'table.py'))
    assert installed, 'the Python package was not installed'
    # The source copy leaves out the local environment and run outputs.
    copied = tmp_path / 'src' / PACKAGE
    assert (copied / 'package.xml').is_file()
    for skipped in ('.venv', 'results', '.git'):
        assert not (copied / skipped).exists()


def test_pip_put_console_scripts_in_the_environment():
    """`pip install -e .` (make venv) puts both scripts beside the interpreter."""
    try:
        importlib.metadata.distribution(PACKAGE)
    except importlib.metadata.PackageNotFoundError:
        pytest.skip('wheelflat_ros is not pip-installed in this environment')
    bindir = os.path.dirname(sys.executable)
    for script in ('track_sim', 'wheelflat-sim'):
        path = os.path.join(bindir, script)
        assert os.path.isfile(path) and os.access(path, os.X_OK), f'{path} missing'


# -- package.xml -------------------------------------------------------------

def test_package_xml_format_and_identity():
    root = package_xml()
    assert root.tag == 'package' and root.get('format') == '3'
    assert root.findtext('name') == PACKAGE
    assert root.findtext('license') == 'Apache-2.0'
    assert root.find('maintainer') is not None and root.find('maintainer').get('email')
    assert root.findtext('description').strip()
    assert root.findtext('export/build_type') == 'ament_python'


def test_versions_agree():
    import wheelflat_ros
    version = package_xml().findtext('version')
    assert re.fullmatch(r'\d+\.\d+\.\d+', version)
    assert setup_version() == version, 'setup.py and package.xml versions differ'
    assert wheelflat_ros.__version__ == version, 'wheelflat_ros.__version__ differs'


def test_exec_depends_cover_the_node():
    missing = NODE_ROS_DEPENDS - depends('exec_depend')
    assert not missing, f'package.xml lacks exec_depend {sorted(missing)}'


def test_test_depends():
    assert {'ament_copyright', 'ament_flake8', 'ament_pep257',
            'python3-pytest'} <= depends('test_depend')


def test_imports_are_declared():
    """Every package the code imports is an exec_depend (and pinned, for pip)."""
    exec_depends = depends('exec_depend')
    pinned = {line.split('==')[0].strip().lower()
              for line in read('requirements.txt').splitlines()
              if line.strip() and not line.lstrip().startswith('#')}
    problems = []
    for folder in (PACKAGE, 'launch'):
        for module, where in sorted(imported_modules(folder).items()):
            if module in sys.stdlib_module_names or module == PACKAGE:
                continue
            if is_ros_module(module):
                if module not in exec_depends:
                    problems.append(f'{where} imports {module}: add <exec_depend>'
                                    f'{module}</exec_depend> to package.xml')
                elif folder == PACKAGE and importlib.util.find_spec(module) is None:
                    problems.append(f'{where} imports {module}, which requirements.txt '
                                    'does not bring')
            elif module in PYTHON_DEPENDS:
                key, pip_name = PYTHON_DEPENDS[module]
                if key not in exec_depends:
                    problems.append(f'{where} imports {module}: add <exec_depend>'
                                    f'{key}</exec_depend> to package.xml')
                if pip_name.lower() not in pinned:
                    problems.append(f'{where} imports {module}: pin {pip_name} in '
                                    'requirements.txt')
            else:
                problems.append(f'{where} imports {module}, an undeclared dependency: '
                                'declare it in package.xml and requirements.txt (and '
                                'PYTHON_DEPENDS in test/test_packaging.py)')
    assert not problems, '\n'.join(problems)


# -- requirements.txt and setup.py ------------------------------------------

def test_requirements_pin_every_package_exactly():
    lines = [line.strip() for line in read('requirements.txt').splitlines()
             if line.strip() and not line.lstrip().startswith('#')]
    assert lines
    loose = [line for line in lines if not re.fullmatch(r'[A-Za-z0-9_.\-]+==[\w.]+', line)]
    assert not loose, f'requirements.txt entries not pinned with ==: {loose}'
    names = [line.split('==')[0].lower() for line in lines]
    assert len(names) == len(set(names)), 'a package is pinned twice'


#: The dependencies whose internals the package uses: each has an upper bound
#: where the package declares it (setup.py, package.xml), and none else has
#: one.  {declared name: the name requirements.txt pins it under}
BOUNDED = {'numba': 'numba', 'rosbags': 'rosbags', 'python3-numba': 'numba',
           'python3-rosbags': 'rosbags', 'rclpy': 'ros-jazzy-rclpy'}


def pinned_versions():
    """{lower-case name: version} of requirements.txt."""
    lines = [line.strip() for line in read('requirements.txt').splitlines()
             if line.strip() and not line.lstrip().startswith('#')]
    return {name.lower(): version for name, version in (line.split('==') for line in lines)}


def test_setup_py_bounds_only_the_dependencies_whose_internals_it_uses():
    from packaging.requirements import Requirement

    tree = ast.parse(read('setup.py'))
    for node in ast.walk(tree):
        if isinstance(node, ast.keyword) and node.arg == 'install_requires':
            requires = [Requirement(r) for r in ast.literal_eval(node.value)]
            break
    else:
        pytest.fail('setup.py has no install_requires')
    pins = pinned_versions()
    problems = []
    for req in requires:
        if req.name not in BOUNDED:
            if str(req.specifier):
                problems.append(f'{req}: only {sorted(set(BOUNDED.values()))} are bounded; '
                                'pins belong in requirements.txt')
            continue
        if not any(s.operator in ('<', '<=') for s in req.specifier):
            problems.append(f'{req.name} needs an upper bound')
        if any(s.operator not in ('<', '<=') for s in req.specifier):
            problems.append(f'{req}: an upper bound only; pins belong in requirements.txt')
        pin = pins[BOUNDED[req.name]]
        if not req.specifier.contains(pin, prereleases=True):
            problems.append(f'{req} excludes the pinned {BOUNDED[req.name]}=={pin}')
    assert {r.name for r in requires} >= {'numba', 'rosbags'}
    assert not problems, problems


def test_package_xml_bounds_only_the_dependencies_whose_internals_it_uses():
    from packaging.version import Version

    pins = pinned_versions()
    problems, bounded = [], set()
    for element in package_xml():
        bounds = {k: v for k, v in element.attrib.items() if k.startswith('version_')}
        name = (element.text or '').strip()
        if not bounds:
            continue
        bounded.add(name)
        if name not in BOUNDED:
            problems.append(f'{element.tag} {name} {bounds}: only {sorted(BOUNDED)} are bounded')
            continue
        pin = Version(pins[BOUNDED[name]])
        for kind, value in bounds.items():
            admits = {'version_lt': pin < Version(value), 'version_lte': pin <= Version(value)}
            if kind not in admits:
                problems.append(f'{name} {kind}={value}: an upper bound only')
            elif not admits[kind]:
                problems.append(f'{name} {kind}={value} excludes the pinned {pin}')
    missing = {n for n in BOUNDED if n in depends('exec_depend')} - bounded
    assert not missing, f'no upper bound on {sorted(missing)} in package.xml'
    assert not problems, problems


def test_setup_cfg_develop_puts_scripts_where_ros2_run_looks():
    # [install] is checked by test_colcon_build, which installs and looks;
    # [develop] is used only by `colcon build --symlink-install`, which no
    # test runs, so its setting is checked here.
    cfg = configparser.ConfigParser(interpolation=None)
    cfg.read_string(read('setup.cfg'))
    assert cfg.get('develop', 'script_dir', fallback=None) == f'$base/lib/{PACKAGE}'
