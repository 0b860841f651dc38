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

"""``wheelflat-sim view``: the running node's topics for Foxglove and Lichtblick.

The bridge is :mod:`wheelflat_ros.node.foxglove_bridge`; this is the command
around it: ``--namespace``, ``--port`` and ``--address`` checked, SIGINT and
SIGTERM caught (either ends it with status 0).  It binds to the loopback
address unless ``--address`` names another, and then says that anyone who
reaches that address can read the streams.  docs/VIEW.md.
"""

import ipaddress
import sys

from .common import CommandError, parse_namespace, PROG, UsageError
from .place import StopSignals

#: The Foxglove WebSocket protocol's customary port.
DEFAULT_PORT = 8765
DEFAULT_ADDRESS = '127.0.0.1'


def add_view(subparsers) -> None:
    """Register ``view``."""
    p = subparsers.add_parser(
        'view', help='serve the running node to Foxglove or Lichtblick (Foxglove WebSocket)',
        description='Serve every topic of the running node track_sim over the Foxglove '
                    'WebSocket protocol, as the node publishes them (CDR, ros2msg schemas), '
                    'for Foxglove or Lichtblick to open at ws://ADDRESS:PORT with the layout '
                    'config/foxglove/site.json.  Ctrl-C stops.')
    p.add_argument('--namespace', metavar='NS', default='/',
                   help="the node's namespace (default /, as `make run` starts it); its "
                        'topics are served under their root-namespace names')
    p.add_argument('--port', metavar='PORT', default=str(DEFAULT_PORT),
                   help=f'TCP port to listen on (default {DEFAULT_PORT}; 0 takes a free one)')
    p.add_argument('--address', metavar='ADDR', default=DEFAULT_ADDRESS,
                   help=f'address to listen on (default {DEFAULT_ADDRESS}, this machine only); '
                        'anyone who reaches another address can read the streams')
    p.set_defaults(handler=_run)


def _port(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        port = -1
    if not 0 <= port <= 65535:
        raise UsageError(f'--port: got {text!r}, allowed a TCP port 0..65535 (0: a free one)')
    return port


def _address(text: str) -> str:
    try:
        return str(ipaddress.ip_address(text.strip('[]')))
    except ValueError:
        raise UsageError(f'--address: got {text!r}, allowed an IP address of this machine '
                         "such as '127.0.0.1' (the default), '::1' or '0.0.0.0'") from None


def exposure_warning(address: str):
    """Return the line that warns of listening on ``address``, or None for a loopback one."""
    if ipaddress.ip_address(address).is_loopback:
        return None
    return (f'{PROG} view: warning: listening on {address}, not on loopback: anyone who '
            'reaches this address can read the streams (the protocol has no authentication)')


def _run(args) -> int:
    """``wheelflat-sim view``: serve the node until Ctrl-C or SIGTERM."""
    namespace = parse_namespace('--namespace', args.namespace)
    port = _port(args.port)
    address = _address(args.address)
    from ..node.foxglove_bridge import BridgeError, FoxgloveBridge
    warning = exposure_warning(address)
    if warning:
        print(warning, file=sys.stderr, flush=True)
    with StopSignals() as signals:
        try:
            return FoxgloveBridge(namespace, address, port, PROG).run(
                lambda: signals.received is not None)
        except BridgeError as exc:
            raise CommandError(str(exc)) from None
