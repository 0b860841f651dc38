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

"""The sweep directory: its description, one directory per case, the table.

Layout (docs/DATASETS.md)::

    DIR/sweep.yaml          the grid, the base parameters, passages, bags,
                            versions; written by the first run, checked by
                            every rerun (a grid that contains the old one
                            extends it)
    DIR/cases/<case_id>/    one finished case: params.yaml, case.json,
                            summary.json (or error.txt), with --bags bag/
    DIR/cases.parquet       one row per case and passage, rebuilt from the
    DIR/cases.csv           case directories at the end of every run
    DIR/wheels.parquet      one row per wheel passage (every wheel of every
    DIR/wheels.csv          passage or train), rebuilt likewise
    DIR/by_name/<name>      a link to each case's directory (sweep.table)
    DIR/.lock               while a sweep runs in DIR (SweepLock)

``case_id`` is the first 16 hex digits of the SHA-256 of the canonical JSON
of the resolved parameters and the number of passages.  A case directory is
made as ``cases/.tmp-<case_id>-*`` and renamed when complete: a case is
finished when ``cases/<case_id>/`` exists.

``summary.json`` is, for one passage, exactly the file ``wheelflat-sim run``
writes; for K > 1 passages it is the JSON list of the K passages'
summaries, in order (passage k is the k-th passage of one Simulation, as
``record --passages K`` runs them).  ``case.json`` holds the case id, the
passages and the entry flat angle of each passage actually used.
"""

import datetime
import hashlib
import json
import os
import shutil
import subprocess
import tempfile
from typing import Any, Dict, List, Mapping, Optional

import yaml

from .. import __version__, schema

FORMAT = 'wheelflat_ros sweep 1'
SPEC = 'sweep.yaml'
CASES = 'cases'
TABLE = 'cases.parquet'
CSV = 'cases.csv'
WHEELS = 'wheels.parquet'
WHEELS_CSV = 'wheels.csv'
CASE_FILE = 'case.json'
SUMMARY = 'summary.json'
ERROR = 'error.txt'
PARAMS = 'params.yaml'
BAG = 'bag'
TMP_PREFIX = '.tmp-'
#: The lock of a running sweep (:class:`SweepLock`).
LOCK = '.lock'
#: What the rerun must match for a sweep directory to be the same sweep.
SAME_SWEEP_KEYS = ('grid', 'base', 'passages', 'bags')
LIBRARIES = ('numba', 'numpy', 'dask', 'distributed', 'pyarrow', 'rosbags')


def case_id(params: Mapping[str, Any], passages: int) -> str:
    """Return the id of a case: 16 hex digits of the hash of its resolved parameters."""
    text = json.dumps({'params': dict(params), 'passages': int(passages)}, sort_keys=True,
                      allow_nan=False, separators=(',', ':'))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def base_of(params: Mapping[str, Any]) -> Dict[str, Any]:
    """Return the resolved parameters that differ from the schema's defaults."""
    defaults = schema.defaults()
    return {name: value for name, value in params.items() if defaults.get(name) != value}


def _commit() -> str:
    """Return the git commit of the package's source tree, or 'unknown'."""
    here = os.path.dirname(os.path.abspath(__file__))
    try:
        done = subprocess.run(['git', 'rev-parse', 'HEAD'], cwd=here, capture_output=True,
                              text=True, timeout=5, check=True)
        return done.stdout.strip() or 'unknown'
    except (OSError, subprocess.SubprocessError):
        return 'unknown'


def _versions() -> Dict[str, str]:
    from importlib import metadata
    out = {}
    for name in LIBRARIES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = 'not installed'
    return out


def describe(grid, base, passages: int, bags: bool, cases: int) -> Dict[str, Any]:
    """Return the contents of ``sweep.yaml`` for a new sweep."""
    return {
        'format': FORMAT,
        'grid': {name: list(values) for name, values in grid.items()},
        'base': dict(base),
        'passages': int(passages),
        'bags': bool(bags),
        'cases': int(cases),
        'created': datetime.datetime.now(datetime.timezone.utc).isoformat(timespec='seconds'),
        'wheelflat_ros': __version__,
        'commit': _commit(),
        'libraries': _versions(),
    }


def _normal(value):
    """Return ``value`` as a YAML round trip gives it back (for comparisons)."""
    return yaml.safe_load(yaml.safe_dump(value))


def current_umask() -> int:
    """Return the process's umask (reading it means setting it: set back at once)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def usual_mode(path: str) -> None:
    """Give ``path`` the mode an ordinary ``open`` or ``mkdir`` would have given it.

    ``tempfile.mkstemp`` makes files of mode 0600 and ``mkdtemp`` directories
    of mode 0700 whatever the umask; a staged file or directory renamed into
    place keeps them.  This sets 0666 (a directory 0777) less the umask.
    """
    full = 0o777 if os.path.isdir(path) else 0o666
    os.chmod(path, full & ~current_umask())


def staged_file(path: str, write) -> None:
    """Write ``path`` through a temporary sibling: ``write(tmp)``, the umask's mode, a rename.

    A reader sees the old file or the new one, never half of it; the
    temporary sibling goes if ``write`` fails.
    """
    fd, tmp = tempfile.mkstemp(prefix=f'.{os.path.basename(path)}.', suffix='.tmp',
                               dir=os.path.dirname(path) or '.')
    os.close(fd)
    try:
        write(tmp)
        usual_mode(tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write(path: str, text: str) -> None:
    """Write ``text`` into ``path`` through a temporary sibling and a rename."""
    def write(tmp):
        with open(tmp, 'w', encoding='utf-8') as stream:
            stream.write(text)
    staged_file(path, write)


def _grid_text(value) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    return f'{value:.12g}' if isinstance(value, float) else str(value)


def differs(spec: Mapping[str, Any], existing: Mapping[str, Any]) -> Optional[str]:
    """Return why ``spec`` cannot run in the sweep ``existing`` describes, or None.

    The same sweep, or one that extends it: the same base, passages and
    bags, the same swept parameters, and every value of the sweep there in
    this grid too (a grid that contains the old one adds cases).
    """
    if not isinstance(existing, dict) or existing.get('format') != FORMAT:
        return f'another format than {FORMAT!r}'
    for key in SAME_SWEEP_KEYS:
        if key != 'grid' and _normal(spec[key]) != existing.get(key):
            return f'another {key}'
    grid, old = _normal(spec['grid']), existing.get('grid')
    if not isinstance(old, dict) or set(grid) != set(old):
        names = ', '.join(sorted(old)) if isinstance(old, dict) else 'none'
        return f'another set of swept parameters: it sweeps {names}'
    for name, values in old.items():
        lacking = [v for v in values if v not in grid[name]]
        if lacking:
            listed = ','.join(_grid_text(v) for v in lacking)
            return f'{name} lacks {listed} of the grid there'
    return None


def extended(spec: Mapping[str, Any], existing: Mapping[str, Any]) -> bool:
    """Tell whether ``spec`` adds values to the grid of the sweep ``existing`` describes."""
    return _normal(spec['grid']) != existing.get('grid')


class Busy(RuntimeError):
    """Another process holds the lock of a sweep directory."""

    def __init__(self, pid: str):
        super().__init__(f'another sweep is running in it (pid {pid or "unknown"})')
        self.pid = pid


class SweepLock:
    """An exclusive lock of a sweep directory for the life of one sweep: ``DIR/.lock``.

    ``fcntl.flock`` on the file, which holds the pid of its owner; taking
    it fails at once with :class:`Busy` if another process holds it.  The
    file is removed on release (the lock is on the file that is at the
    path: one taken on a file removed meanwhile is taken again), and the
    kernel drops the lock of a killed process by itself.
    """

    def __init__(self, root: str):
        self.path = os.path.join(root, LOCK)
        self._fd = None

    def __enter__(self):
        import fcntl
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                try:
                    pid = os.read(fd, 32).decode('ascii', 'replace').strip()
                finally:
                    os.close(fd)
                raise Busy(pid) from None
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)                # its owner removed it as we opened it: again
        os.ftruncate(fd, 0)
        os.write(fd, f'{os.getpid()}\n'.encode())
        self._fd = fd
        return self

    def __exit__(self, *exc):
        if self._fd is not None:
            try:
                os.unlink(self.path)
            except OSError:
                pass
            os.close(self._fd)
            self._fd = None
        return False


class SweepDir:
    """The paths of a sweep directory."""

    def __init__(self, root: str):
        self.root = root
        self.spec = os.path.join(root, SPEC)
        self.cases = os.path.join(root, CASES)
        self.table = os.path.join(root, TABLE)
        self.csv = os.path.join(root, CSV)
        self.wheels = os.path.join(root, WHEELS)
        self.wheels_csv = os.path.join(root, WHEELS_CSV)

    def case(self, cid: str) -> str:
        """Return the directory of case ``cid``."""
        return os.path.join(self.cases, cid)

    def read_spec(self) -> Optional[Dict[str, Any]]:
        """Return ``sweep.yaml`` (None if there is none)."""
        if not os.path.exists(self.spec):
            return None
        with open(self.spec, encoding='utf-8') as stream:
            return yaml.safe_load(stream)

    def create(self, spec: Mapping[str, Any]) -> None:
        """Make the directory and write ``sweep.yaml`` (once; again with a grid extended).

        An extended grid keeps the stamps of the run that created the sweep.
        """
        existing = self.read_spec()
        if existing is None or extended(spec, existing):
            if existing is not None:
                spec = dict(existing, grid=dict(spec['grid']), cases=spec['cases'])
            head = '# A wheelflat_ros parameter sweep (wheelflat-sim sweep; docs/DATASETS.md)\n'
            atomic_write(self.spec, head + yaml.safe_dump(_normal(dict(spec)),
                                                          sort_keys=False))
        os.makedirs(self.cases, exist_ok=True)

    def finished(self) -> set:
        """Return the ids of the finished cases."""
        if not os.path.isdir(self.cases):
            return set()
        return {n for n in os.listdir(self.cases)
                if not n.startswith('.') and os.path.isdir(os.path.join(self.cases, n))}

    def clean(self) -> int:
        """Remove the temporary case directories of killed runs; return how many."""
        removed = 0
        if os.path.isdir(self.cases):
            for name in os.listdir(self.cases):
                if name.startswith(TMP_PREFIX):
                    shutil.rmtree(os.path.join(self.cases, name), ignore_errors=True)
                    removed += 1
        return removed


def begin_case(root: str, cid: str) -> str:
    """Return a new temporary directory for case ``cid`` (see :func:`commit_case`)."""
    folder = os.path.join(root, CASES)
    os.makedirs(folder, exist_ok=True)
    tmp = tempfile.mkdtemp(prefix=f'{TMP_PREFIX}{cid}-', dir=folder)
    usual_mode(tmp)
    return tmp


def commit_case(root: str, cid: str, tmp: str) -> bool:
    """Rename ``tmp`` to the case directory; False if another run finished it first."""
    try:
        os.rename(tmp, os.path.join(root, CASES, cid))
        return True
    except OSError:
        if os.path.isdir(os.path.join(root, CASES, cid)):
            shutil.rmtree(tmp, ignore_errors=True)
            return False
        raise


def _read_json(path: str):
    with open(path, encoding='utf-8') as stream:
        return json.load(stream)


def read_case(folder: str) -> Dict[str, Any]:
    """Return a finished case: ``params``, ``case`` (case.json), ``summaries``, ``error``."""
    with open(os.path.join(folder, PARAMS), encoding='utf-8') as stream:
        params = yaml.safe_load(stream)[schema.NODE_NAME]['ros__parameters']
    case = _read_json(os.path.join(folder, CASE_FILE))
    error = None
    summaries: List[Dict[str, Any]] = []
    if os.path.exists(os.path.join(folder, ERROR)):
        with open(os.path.join(folder, ERROR), encoding='utf-8') as stream:
            error = stream.read().strip()
    else:
        data = _read_json(os.path.join(folder, SUMMARY))
        summaries = data if isinstance(data, list) else [data]
    return {'params': params, 'case': case, 'summaries': summaries, 'error': error}
