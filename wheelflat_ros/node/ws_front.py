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

"""The WebSocket front of ``wheelflat-sim view``: both names of the Foxglove protocol on one port.

The Foxglove SDK's server accepts a WebSocket handshake only for the
subprotocol ``foxglove.sdk.v1`` (0.30 also ``foxglove.sdk.v1.1``) and
answers 400 to a client that offers ``foxglove.websocket.v1`` alone, which
is what the open-source clients offer (``@foxglove/ws-protocol``,
Lichtblick before it learnt the new name).  The two names denote the same
protocol today (docs/VIEW.md).  :class:`SubprotocolFront` listens on the
public address and relays each connection, byte for byte, to the SDK's
server on a loopback port of its own; in the handshake of a client that
offers only ``foxglove.websocket.v1`` it asks the SDK for
``foxglove.sdk.v1`` and answers the client with the name it offered.
Nothing after the handshake is looked at.  A client that offers an SDK name
passes unchanged; one that offers neither gets the SDK's own refusal.

The SDK (0.26 to 0.30 at least) sends a new client the advertisement of
its channels before it records them as advertised to that client, so a
subscription that comes back at once can find the channel unknown ("Unknown
channel ID").  The front holds what a new client sends for :data:`HOLD_S`
(the advertisement is recorded by then) and relays it after.

The relay is two threads per connection with blocking sends: a client that
reads nothing stops its relay thread, the SDK's socket to it fills, and the
SDK's bounded per-client queue drops that client's oldest messages, so the
memory held for it stays bounded.
"""

import socket
import threading
from typing import List, Optional, Tuple

#: The subprotocol the open-source clients offer.
LEGACY_SUBPROTOCOL = 'foxglove.websocket.v1'
#: The subprotocol the SDK's server speaks (and the Foxglove app offers).
SDK_SUBPROTOCOL = 'foxglove.sdk.v1'
#: Largest HTTP head (request or response) the front reads before it gives up.
MAX_HEAD = 65536
#: Seconds a client has to send its handshake.
HANDSHAKE_S = 10.0
#: Bytes one relay read takes at most.
CHUNK = 65536
#: Seconds a new connection's client-to-server bytes wait before they are relayed.
HOLD_S = 0.1


def offered_subprotocols(head: bytes) -> List[str]:
    """Return the subprotocols a handshake request offers, in order (every such header)."""
    offered = []
    for line in head.split(b'\r\n')[1:]:
        name, _, value = line.partition(b':')
        if name.strip().lower() == b'sec-websocket-protocol':
            offered += [v.strip() for v in value.decode('latin-1').split(',') if v.strip()]
    return offered


def _replace_header(head: bytes, header: bytes, value: bytes) -> bytes:
    """Return ``head`` with its ``header`` lines replaced by one ``header: value``."""
    lines = head.split(b'\r\n')
    kept, at = [], None
    for line in lines:
        if line.partition(b':')[0].strip().lower() == header:
            at = len(kept) if at is None else at
            continue
        kept.append(line)
    new = header + b': ' + value
    kept.insert(at if at is not None else 1, new)
    return b'\r\n'.join(kept)


def rewrite_request(head: bytes) -> Tuple[bytes, bool]:
    """Return the request head to send the SDK, and whether the client speaks the legacy name.

    A client that offers an SDK subprotocol (``foxglove.sdk.*``) keeps its
    head; one that offers ``foxglove.websocket.v1`` and no SDK name gets
    ``foxglove.sdk.v1`` asked for in its place.
    """
    offered = offered_subprotocols(head)
    if any(p.startswith('foxglove.sdk.') for p in offered) or LEGACY_SUBPROTOCOL not in offered:
        return head, False
    return _replace_header(head, b'sec-websocket-protocol', SDK_SUBPROTOCOL.encode()), True


def rewrite_response(head: bytes) -> bytes:
    """Return the SDK's response head with its subprotocol answered as the legacy name."""
    if head.split(b'\r\n', 1)[0].split(b' ')[1:2] != [b'101']:
        return head                         # a refusal: passed on as it is
    return _replace_header(head, b'sec-websocket-protocol', LEGACY_SUBPROTOCOL.encode())


def _read_head(sock) -> Tuple[bytes, bytes]:
    """Read an HTTP head (up to the empty line); return it and the bytes read past it."""
    data = b''
    while b'\r\n\r\n' not in data:
        if len(data) > MAX_HEAD:
            raise ConnectionError('HTTP head too long')
        chunk = sock.recv(CHUNK)
        if not chunk:
            raise ConnectionError('closed during the handshake')
        data += chunk
    head, _, rest = data.partition(b'\r\n\r\n')
    return head, rest


def _pump(source, sink) -> None:
    """Copy ``source`` to ``sink`` until either ends; then end both."""
    try:
        while True:
            chunk = source.recv(CHUNK)
            if not chunk:
                break
            sink.sendall(chunk)
    except OSError:
        pass
    for sock in (sink, source):
        try:
            sock.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass


class SubprotocolFront:
    """Listen on ``(host, port)``; relay each connection to the SDK server at ``inner_port``.

    ``port`` 0 takes a free one (:attr:`port` tells which).  :meth:`start`
    runs the accept loop in a thread; :meth:`stop` closes the listener and
    every connection.  :attr:`connections` counts the connections accepted,
    :attr:`legacy` those that spoke ``foxglove.websocket.v1``.
    """

    def __init__(self, host: str, port: int, inner_port: int):
        self.inner = ('127.0.0.1', inner_port)
        family = socket.AF_INET6 if ':' in host else socket.AF_INET
        self._listener = socket.socket(family, socket.SOCK_STREAM)
        self._listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._listener.bind((host, port))
        self._listener.listen(64)
        self.port = self._listener.getsockname()[1]
        self.connections = 0
        self.legacy = 0
        self._open = set()
        self._lock = threading.Lock()
        self._stopped = threading.Event()
        self._thread: Optional[threading.Thread] = None

    def start(self) -> None:
        """Accept connections in a daemon thread."""
        self._thread = threading.Thread(target=self._accept, name='ws-front', daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Close the listener and every open connection."""
        self._stopped.set()
        try:
            self._listener.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
        self._listener.close()
        with self._lock:
            socks = list(self._open)
        for sock in socks:
            try:
                sock.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
        if self._thread is not None:
            self._thread.join(2.0)

    @property
    def open_connections(self) -> int:
        """Return the connections relayed now."""
        with self._lock:
            return len(self._open) // 2

    def _accept(self) -> None:
        while not self._stopped.is_set():
            try:
                client, _ = self._listener.accept()
            except OSError:
                return
            self.connections += 1
            threading.Thread(target=self._serve, args=(client,), name='ws-front-conn',
                             daemon=True).start()

    def _serve(self, client) -> None:
        inner = None
        try:
            client.settimeout(HANDSHAKE_S)
            head, rest = _read_head(client)
            head, legacy = rewrite_request(head)
            inner = socket.create_connection(self.inner, timeout=HANDSHAKE_S)
            inner.sendall(head + b'\r\n\r\n' + rest)
            answer, extra = _read_head(inner)
            if legacy:
                answer = rewrite_response(answer)
                self.legacy += 1
            client.sendall(answer + b'\r\n\r\n' + extra)
        except OSError:
            for sock in (client, inner):
                if sock is not None:
                    sock.close()
            return
        for sock in (client, inner):
            sock.settimeout(None)
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        with self._lock:
            self._open.update((client, inner))
        back = threading.Thread(target=_pump, args=(inner, client), name='ws-front-out',
                                daemon=True)
        back.start()
        self._stopped.wait(HOLD_S)          # the SDK's record of its advertisement first
        _pump(client, inner)
        back.join()
        with self._lock:
            self._open.difference_update((client, inner))
        client.close()
        inner.close()
