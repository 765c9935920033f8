"""The fake board's ports: a pseudo-terminal, or a TCP socket on loopback.

Both behave like the board's USB CDC port seen from the board: bytes sent
while no host has the port open are lost (nothing stale is waiting when the
host opens it), ``unplug`` makes the port disappear (the host's read fails,
as when the cable is pulled) and ``plug`` brings it back under the same
name. A pseudo-terminal's slave gets a new ``/dev/pts/N`` name each time, so
:class:`PtyPort` can keep a stable symlink to it (``link``), as udev's
``/dev/serial/by-id/...`` names do for a real board. :class:`ListenPort`
serves one host at a time on an address in 127.0.0.0/8 only
(:func:`parse_listen_address`); the host opens ``socket://127.0.0.1:PORT``.
"""

from __future__ import annotations

import contextlib
import ipaddress
import logging
import os
import select
import socket
import tty
from pathlib import Path

from interfaces.errors import DeviceError

__all__ = ["ListenPort", "PtyPort", "parse_listen_address"]

log = logging.getLogger(__name__)


class PtyPort:
    """The board's end of a pseudo-terminal.

    Parameters
    ----------
    link : Path, optional
        Keep a symlink here to the current slave (replaced atomically on
        re-plug, removed while unplugged); the host opens it as its port.
    """

    def __init__(self, link: str | Path | None = None) -> None:
        self.link = None if link is None else Path(link)
        if self.link is not None and self.link.exists() and not self.link.is_symlink():
            raise ValueError(f"--link {str(self.link)!r} exists and is not a symlink: refusing to replace it")
        self._master = -1
        self._name = ""
        self.plug()

    @property
    def url(self) -> str:
        """What the host opens: the symlink, or the slave's device path."""
        return str(self.link) if self.link is not None else self._name

    def plug(self) -> None:
        """A new pseudo-terminal (and the symlink pointed at it)."""
        master, slave = os.openpty()
        tty.setraw(slave)
        self._name = os.ttyname(slave)
        os.close(slave)  # the host's open is the only one: POLLHUP on the master says nobody listens
        os.set_blocking(master, False)
        self._master = master
        if self.link is not None:
            tmp = self.link.with_name(f".{self.link.name}.{os.getpid()}")
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()
            os.symlink(self._name, tmp)
            os.replace(tmp, self.link)

    def attached(self) -> bool:
        """True while a host has the slave open."""
        if self._master < 0:
            return False
        poller = select.poll()
        poller.register(self._master, select.POLLOUT)
        return not any(events & select.POLLHUP for _, events in poller.poll(0))

    def write(self, data: bytes) -> bool:
        """Send ``data``; False when it was lost (no host, or its input buffer is full)."""
        if self._master < 0:
            return False
        try:
            return os.write(self._master, data) == len(data)
        except (BlockingIOError, OSError):  # EAGAIN: the host stopped reading; EIO: it just closed
            return False

    def unplug(self) -> None:
        """Close the master: the host's reads fail; the symlink goes too."""
        if self.link is not None:
            with contextlib.suppress(FileNotFoundError):
                self.link.unlink()
        if self._master >= 0:
            os.close(self._master)
            self._master = -1

    def close(self) -> None:
        """Unplug for good (idempotent)."""
        self.unplug()


def parse_listen_address(text: str) -> tuple[str, int]:
    """``HOST:PORT`` with HOST in 127.0.0.0/8 (or ``localhost``) and PORT 0..65535 (0: any free port).

    Raises
    ------
    ValueError
        For anything else, naming the text: the fake skin never listens off this machine.
    """
    host, sep, port_text = text.rpartition(":")
    host = "127.0.0.1" if host == "localhost" else host
    try:
        address = ipaddress.IPv4Address(host)
        port = int(port_text)
    except ValueError:
        address, port = None, -1
    if not sep or address is None or not 0 <= port <= 65535:
        raise ValueError(f"listen address {text!r}: expected HOST:PORT, e.g. 127.0.0.1:7000")
    if not address.is_loopback:
        raise ValueError(f"listen address {text!r} is not on loopback: the fake skin only listens on "
                         "127.0.0.0/8 (e.g. 127.0.0.1:7000)")
    return str(address), port


class ListenPort:
    """A TCP server on loopback for one host at a time (``socket://`` URLs).

    Parameters
    ----------
    host : str
        An address in 127.0.0.0/8 (checked again here).
    port : int
        0 picks a free port; re-plugging reuses the one it got.
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 0) -> None:
        self._host, self._port = parse_listen_address(f"{host}:{port}")
        self._server: socket.socket | None = None
        self._client: socket.socket | None = None
        self.plug()

    @property
    def url(self) -> str:
        return f"socket://{self._host}:{self._port}"

    def plug(self) -> None:
        """Listen (again, on the same port)."""
        server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            server.bind((self._host, self._port))
        except OSError as exc:
            server.close()
            raise DeviceError(f"cannot listen on {self._host}:{self._port}: {exc.strerror or exc}") from exc
        server.listen(1)
        server.setblocking(False)
        self._port = server.getsockname()[1]
        self._server = server

    def attached(self) -> bool:
        """True while a host is connected (a new connection replaces the old one)."""
        if self._server is None:
            return False
        try:
            client, _ = self._server.accept()
        except BlockingIOError:
            pass
        else:
            self._drop_client()
            client.setblocking(False)
            self._client = client
        if self._client is None:
            return False
        try:
            if self._client.recv(1, socket.MSG_PEEK) == b"":  # the host closed its end
                self._drop_client()
        except BlockingIOError:
            pass
        except OSError:
            self._drop_client()
        return self._client is not None

    def write(self, data: bytes) -> bool:
        if self._client is None:
            return False
        try:
            return self._client.send(data) == len(data)
        except BlockingIOError:
            return False
        except OSError:
            self._drop_client()
            return False

    def _drop_client(self) -> None:
        if self._client is not None:
            self._client.close()
            self._client = None

    def unplug(self) -> None:
        """Drop the host and stop listening: its reads fail, a new connection is refused."""
        self._drop_client()
        if self._server is not None:
            self._server.close()
            self._server = None

    def close(self) -> None:
        self.unplug()
