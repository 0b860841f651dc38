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

"""What every subcommand of ``wheelflat-sim`` shares: its errors and input checks.

A subcommand's handler raises :class:`CommandError` (exit status 1) or
:class:`UsageError` (bad input, exit status 2) with a one-line message,
which :func:`wheelflat_ros.commands.main.main` prints as
``wheelflat-sim: error: ...``.  The checks here (:func:`parse_seconds`,
:func:`parse_count`, :func:`check_out_dir`, :func:`resolve_params`) name
the option and what it allows, and run before anything is written;
:func:`write_staged` writes a command's files into a temporary sibling of
the output directory and moves them in last, so a failed command leaves
the directory as it was.  :func:`params_yaml` (the schema's) renders a
run's resolved parameters as the params.yaml it writes.
"""

import math
import os
import shutil
import tempfile
from typing import Any, Dict, List, Optional

from .. import schema
from ..schema import ParameterError, params_yaml
from ..sweep.store import usual_mode

__all__ = ['add_parameter_options', 'check_out_dir', 'CommandError', 'EXIT_FAILED', 'EXIT_USAGE',
           'OUT_ALLOWED', 'params_yaml', 'parse_count', 'parse_duration', 'parse_namespace',
           'parse_seconds', 'PROG',
           'read_params', 'resolve_params', 'UsageError', 'write_staged']

PROG = 'wheelflat-sim'
EXIT_FAILED = 1
EXIT_USAGE = 2


class CommandError(Exception):
    """An error that ends the command with a one-line message and ``status``."""

    status = EXIT_FAILED


class UsageError(CommandError):
    """Bad command-line input."""

    status = EXIT_USAGE


def resolve_params(params_file: Optional[str], assignments) -> Dict[str, Any]:
    """Return the parameters: the file's, then each ``name=value`` in order, validated."""
    return schema.resolve(read_params(params_file, assignments))


def read_params(params_file: Optional[str], assignments) -> Dict[str, Any]:
    """Return the values the file and the ``name=value`` give, each valid, not yet resolved.

    Each value is checked on its own; what holds between them is checked by
    schema.resolve (:func:`resolve_params`).
    """
    values: Dict[str, Any] = {}
    if params_file is not None:
        raw = schema.load_params_file(params_file)
        for name, value in raw.items():
            try:
                values[name] = schema.lookup(name).validate(value)
            except ParameterError as exc:
                raise ParameterError(f'params file {params_file!r}: {exc}') from None
    for text in assignments:
        try:
            name, value = schema.parse_assignment(text)
        except ParameterError as exc:
            message = str(exc)
            if not message.startswith('--set'):
                message = f'--set {text!r}: {message}'
            raise ParameterError(message) from None
        values[name] = value
    return values


def add_parameter_options(parser) -> None:
    """Add ``--params FILE`` and ``--set NAME=VALUE`` (read by :func:`resolve_params`)."""
    parser.add_argument('--params', metavar='FILE',
                        help='parameters file (ROS layout or a flat mapping), applied first')
    parser.add_argument('--set', metavar='NAME=VALUE', action='append',
                        help='set one parameter (repeatable, applied in order after --params)')


def parse_seconds(option: str, text: Optional[str], default=None) -> Optional[float]:
    """Return ``option``'s value, a finite number of seconds > 0 (``default`` if not given).

    Raises UsageError naming the option and what it allows.
    """
    if text is None:
        return default
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0.0):
        raise UsageError(f'{option}: got {text!r}, allowed a finite number of seconds > 0')
    return value


def parse_count(option: str, text: Optional[str], minimum: int, what: str = 'a whole number',
                default=None) -> Optional[int]:
    """Return ``option``'s value, a whole number >= ``minimum`` (``default`` if not given).

    Raises UsageError naming the option and what it allows (``what`` >= minimum).
    """
    if text is None:
        return default
    try:
        value = int(text)
    except ValueError:
        value = minimum - 1
    if value < minimum:
        raise UsageError(f'{option}: got {text!r}, allowed {what} >= {minimum}')
    return value


def parse_namespace(option: str, text: str) -> str:
    """Return ``text`` as an absolute ROS namespace ending in '/' ('/' itself for the root).

    Raises UsageError naming ``option`` for anything but names of letters, digits and
    underscores, not starting with a digit, separated by '/'.
    """
    names = [part for part in text.strip().split('/') if part]
    if any(not name.replace('_', 'a').isalnum() or not name.isascii() or name[0].isdigit()
           for name in names):
        raise UsageError(f'{option}: got {text!r}, allowed a ROS namespace such as '
                         "'/' or '/site_a'")
    return '/' + ''.join(f'{name}/' for name in names)


def parse_duration(text: Optional[str]) -> Optional[float]:
    """Return ``--duration`` in seconds (None: the whole passage), or raise UsageError."""
    return parse_seconds('--duration', text)


OUT_ALLOWED = 'allowed a directory that can be written, or a new path where one can be made'


def check_out_dir(path: str) -> str:
    """Return the absolute output directory if the command can write it, or raise UsageError.

    Rehearses :func:`write_staged` without leaving anything behind: it makes
    the missing parents, a temporary directory beside DIR (and one in DIR if
    DIR exists), and removes them again.  So a place that cannot take the
    results is reported before the run, not after it.  An existing DIR is
    returned as its real path: a symbolic link to a directory is followed,
    by every command alike (the files go into the directory it names, the
    link stays).
    """
    if not path:
        raise UsageError(f'--out: got an empty path, {OUT_ALLOWED}')
    out = os.path.abspath(path)
    where = f'--out {path!r}'
    if os.path.islink(out) and not os.path.exists(out):
        raise UsageError(f'{where}: is a symbolic link to nothing, {OUT_ALLOWED}')
    if os.path.exists(out) and not os.path.isdir(out):
        raise UsageError(f'{where}: exists and is not a directory, {OUT_ALLOWED}')
    if os.path.isdir(out):
        out = os.path.realpath(out)
    parent = os.path.dirname(out)
    missing = []
    existing = parent
    while not os.path.lexists(existing):      # a link to nothing is no way through
        missing.append(existing)
        existing = os.path.dirname(existing)
    if not os.path.isdir(existing):
        raise UsageError(f'{where}: {existing!r} is not a directory, {OUT_ALLOWED}')
    made = []
    folder = existing
    try:
        for folder in reversed(missing):
            os.mkdir(folder)
            made.append(folder)
        for folder in (parent, out) if os.path.isdir(out) else (parent,):
            os.rmdir(tempfile.mkdtemp(prefix=f'.{os.path.basename(out)}.tmp-', dir=folder))
    except OSError as exc:
        raise UsageError(f'{where}: cannot write into {folder!r} '
                         f'({exc.strerror or exc}), {OUT_ALLOWED}') from None
    finally:
        for folder in reversed(made):
            try:
                os.rmdir(folder)
            except OSError:
                pass
    return out


def write_staged(out: str, write) -> List[str]:
    """Run ``write(tmp)`` on a temporary sibling of ``out``, then move its files into ``out``.

    ``write`` returns the names (relative to tmp) of the files it wrote.
    Nothing of ``out`` changes unless every file was written: ``out`` is
    created by renaming tmp, or, if it exists, gets the files one by one
    (other files in it stay).  Used by ``run`` and ``plot``.
    """
    parent = os.path.dirname(out)
    os.makedirs(parent, exist_ok=True)
    tmp = tempfile.mkdtemp(prefix=f'.{os.path.basename(out)}.tmp-', dir=parent)
    try:
        usual_mode(tmp)
        names = write(tmp)
        if os.path.isdir(out):
            for name in names:
                os.makedirs(os.path.dirname(os.path.join(out, name)), exist_ok=True)
                os.replace(os.path.join(tmp, name), os.path.join(out, name))
            shutil.rmtree(tmp, ignore_errors=True)
        else:
            os.rename(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return names
