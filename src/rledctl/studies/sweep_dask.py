"""A sweep's Dask plumbing: :func:`check_scheduler` (a ``--scheduler`` probed before use), the
client (a local cluster of one-thread worker processes, or a running scheduler), the progress
bar, and Dask's output sent to ``sweep.log``."""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from rledctl.errors import ConfigError

__all__ = ["CONNECT_TIMEOUT", "check_scheduler"]


#: Seconds to connect to a ``--scheduler`` and see it answer as a Dask scheduler.
CONNECT_TIMEOUT = 10.0


def check_scheduler(address: str, timeout: float = CONNECT_TIMEOUT) -> None:
    """Check that ``address`` is a Dask scheduler answering within ``timeout`` seconds.

    For ``tcp://host:port`` (or ``host:port``): connect and wait for Dask's handshake (a
    scheduler speaks first); other schemes (``tls://``, ...) are left to Dask. Raises
    :class:`ConfigError`: one line for a refused or timed-out connection, an unknown host,
    or a peer that is not a Dask scheduler (an HTTP server such as the dashboard: the
    scheduler's port is usually 8786).
    """
    import socket

    scheme, _, rest = address.rpartition("://")
    if scheme not in ("", "tcp"):
        return
    host, _, port_text = rest.rpartition(":")
    host = host.strip("[]")
    if not host or not port_text.isdigit():
        raise ConfigError(f"--scheduler {address}: expected tcp://HOST:PORT")
    deadline = time.monotonic() + timeout
    try:
        sock = socket.create_connection((host, int(port_text)), timeout=timeout)
    except TimeoutError:
        raise ConfigError(f"--scheduler {address}: no connection within {timeout:g} s") from None
    except OSError as exc:
        raise ConfigError(f"--scheduler {address}: cannot connect: {exc.strerror or exc}") from None
    try:
        greeting = _greeting(sock, deadline)
    except OSError as exc:
        raise ConfigError(
            f"--scheduler {address}: the connection failed: {exc.strerror or exc}"
        ) from None
    finally:
        sock.close()
    if greeting is None:
        raise ConfigError(
            f"--scheduler {address}: connected, but no Dask handshake within {timeout:g} s: "
            "not a Dask scheduler (the scheduler's port is usually 8786)"
        )
    if greeting.startswith(b"HTTP/"):
        raise ConfigError(
            f"--scheduler {address}: an HTTP server (the dashboard?), not a Dask scheduler "
            "(its port is usually 8786; the dashboard's 8787)"
        )
    if b"compression" not in greeting:
        said = greeting[:24].decode("ascii", "replace")
        said = "".join(c if c.isprintable() else "." for c in said)
        closed = " and closed the connection" if not greeting else ""
        raise ConfigError(f"--scheduler {address}: not a Dask scheduler (it said {said!r}{closed})")


def _greeting(sock: Any, deadline: float, quiet: float = 2.0) -> bytes | None:
    """What the peer sends first (a Dask scheduler speaks at once); after ``quiet`` s of
    silence, an HTTP request tells an HTTP server by its answer. None: silent until the
    deadline."""
    sock.settimeout(max(min(quiet, deadline - time.monotonic()), 0.05))
    try:
        return sock.recv(256)
    except TimeoutError:
        pass
    if time.monotonic() >= deadline:
        return None
    sock.sendall(b"GET / HTTP/1.0\r\n\r\n")
    sock.settimeout(max(deadline - time.monotonic(), 0.05))
    try:
        return sock.recv(256)
    except TimeoutError:
        return None


def _worker_count(client) -> int:
    try:
        return max(1, len(client.scheduler_info().get("workers", {})))
    except Exception:
        return 1


@contextlib.contextmanager
def _client(scheduler: Any, workers: int | None) -> Iterator[Any]:
    from distributed import Client, LocalCluster

    if isinstance(scheduler, Client):
        yield scheduler
    elif scheduler:
        with Client(scheduler) as client:
            yield client
    else:
        n = workers or os.cpu_count() or 1
        with (
            LocalCluster(
                n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0"
            ) as cluster,
            Client(cluster) as client,
        ):
            yield client


class _Bar:
    """Rich progress over completed runs with ok / diverged / error counts (or nothing)."""

    def __init__(self, total: int, name: str, stream: Any):
        self.total, self.name, self.stream = total, name, stream
        self.enabled = bool(stream)
        self.counts = {"ok": 0, "diverged": 0, "error": 0}

    def __enter__(self) -> _Bar:
        if self.enabled:
            from rich.console import Console
            from rich.progress import Progress

            file = self.stream if hasattr(self.stream, "write") else None
            self.bar = Progress(console=Console(file=file, stderr=file is None))
            self.bar.start()
            self.task = self.bar.add_task(self.name, total=self.total)
        return self

    def advance(self, status: str) -> None:
        self.counts[status] = self.counts.get(status, 0) + 1
        if self.enabled:
            text = " ".join(f"{v} {k}" for k, v in self.counts.items())
            self.bar.update(self.task, advance=1, description=f"{self.name}: {text}")

    def __exit__(self, *exc: Any) -> None:
        if self.enabled:
            self.bar.stop()


@contextlib.contextmanager
def _dask_output_to(log: Path) -> Iterator[Any]:
    """Send file descriptor 2 (Dask's logging, worker processes, tracebacks) to ``log``.

    Yields a text stream on the original stderr (for the progress bar). The worker
    processes started meanwhile inherit the redirection. ``log`` is appended to.
    """
    import sys

    try:
        saved = os.dup(2)
    except OSError:  # no fd 2: nothing to redirect
        yield sys.stderr
        return
    with open(log, "ab") as fh:
        fh.write(f"--- rledctl sweep {time.strftime('%Y-%m-%d %H:%M:%S')}\n".encode())
        fh.flush()
        sys.stderr.flush()
        os.dup2(fh.fileno(), 2)
        terminal = os.fdopen(os.dup(saved), "w", encoding="utf-8", errors="replace")
        try:
            yield terminal
        finally:
            with contextlib.suppress(Exception):
                sys.stderr.flush()
            terminal.close()
            os.dup2(saved, 2)
            os.close(saved)
