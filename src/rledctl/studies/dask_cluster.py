"""The Dask cluster a sweep runs on: a running scheduler probed first, or a local cluster of
one-thread workers; the progress bar, and Dask's output kept out of the terminal."""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from rledctl.errors import ConfigError
from rledctl.interrupt import received

__all__ = [
    "CONNECT_TIMEOUT",
    "HANDSHAKE_QUIET",
    "check_scheduler",
    "worker_count",
    "WORKER_ENVIRON",
    "LOCAL_CONFIG",
    "dask_client",
    "ProgressBar",
    "dask_output_to",
]


#: Seconds to connect to a ``--scheduler`` and see it answer as a Dask scheduler.
CONNECT_TIMEOUT = 10.0


#: Seconds of silence after connecting to a ``--scheduler`` (a Dask scheduler speaks at
#: once) before :func:`check_scheduler` asks the peer in HTTP whether it is a web server.
HANDSHAKE_QUIET = 2.0


def check_scheduler(address: str, timeout: float = CONNECT_TIMEOUT) -> None:
    """Check that ``address`` is a Dask scheduler answering within ``timeout`` seconds.

    For ``tcp://host:port`` (or ``host:port``): connect and wait for Dask's handshake (a scheduler
    speaks first). Raises :class:`ConfigError`: one line for another scheme (``tls://`` needs Dask's
    security objects, ``ws://``, ``ucx://`` their transports, and ``udp://`` is none of Dask's: pass
    a configured ``distributed.Client`` to :func:`~rledctl.studies.sweep.run_sweep` instead), a
    refused or timed-out connection, an unknown host, or a peer that is not a Dask scheduler (an
    HTTP server such as the dashboard: the scheduler's port is usually 8786).
    """
    import socket

    scheme, _, rest = address.rpartition("://")
    if scheme not in ("", "tcp"):
        known = scheme in ("tls", "ws", "wss", "ucx", "inproc")
        why = (
            f"Dask's '{scheme}' transport needs its configuration (TLS certificates, ...)"
            if known
            else f"'{scheme}' is not a Dask transport"
        )
        raise ConfigError(
            f"--scheduler {address}: {why}; rledctl sweep connects to tcp://HOST:PORT "
            "(other transports: pass a configured distributed.Client to "
            "rledctl.studies.sweep.run_sweep)"
        )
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


def _greeting(sock: Any, deadline: float) -> bytes | None:
    """What the peer sends first (a Dask scheduler speaks at once); after
    :data:`HANDSHAKE_QUIET` s of silence, an HTTP request tells an HTTP server by its
    answer. None: silent until the deadline."""
    sock.settimeout(max(min(HANDSHAKE_QUIET, deadline - time.monotonic()), 0.05))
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


def worker_count(client) -> int:
    try:
        return max(1, len(client.scheduler_info().get("workers", {})))
    except Exception:
        return 1


#: The environment of the local workers a sweep starts, over Dask's (its nanny's
#: ``pre-spawn-environ``): glibc's malloc keeps freed memory for the next task. Dask sets
#: ``MALLOC_TRIM_THRESHOLD_=65536``, which also fixes the mmap threshold at 128 KiB, so every
#: array a task frees goes back to the system and the next task faults its memory in afresh
#: — an ensemble task's member logs (Panda, 32 members of 5 s: ~320 MB) cost 0.4–0.7 s of a
#: 3 s task that way (measured; ~0.07 s reused). Arrays up to 32 MiB now come from the heap,
#: which keeps up to 1 GiB free: a worker's memory stays at its largest task's.
WORKER_ENVIRON = {"MALLOC_TRIM_THRESHOLD_": 1 << 30, "MALLOC_MMAP_THRESHOLD_": 1 << 25}


#: Dask settings of the local cluster a sweep starts (over Dask's own): no statistical
#: profiler in the workers (a stack sample of the running task every 10 ms, for a dashboard
#: page), the system monitors (psutil reads of each process, for the dashboard's plots) every
#: 2 s rather than 0.5 s and the nannies' memory checks every 0.5 s rather than 0.1 s. All
#: of it ran in the sweep's 2-core budget: the monitors of the scheduler and the two nannies
#: live in the client's process (py-spy, 192 Panda points: ~5 % of its samples).
LOCAL_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.worker.memory.monitor-interval": "500ms",
}


@contextlib.contextmanager
def dask_client(scheduler: Any, workers: int | None) -> Iterator[Any]:
    from distributed import Client, LocalCluster

    if isinstance(scheduler, Client):
        yield scheduler
    elif scheduler:
        with Client(scheduler) as client:
            yield client
    else:
        import multiprocessing

        n = workers or os.cpu_count() or 1
        started: list[Any] = []  # the cluster, even while its start-up is interrupted
        others = set(multiprocessing.active_children())  # not the cluster's: left alone

        class _Cluster(LocalCluster):
            def __init__(self, *args: Any, **kwargs: Any):
                started.append(self)
                super().__init__(*args, **kwargs)

        import dask

        environ = {**dask.config.get("distributed.nanny.pre-spawn-environ"), **WORKER_ENVIRON}
        try:
            with (
                dask.config.set({**LOCAL_CONFIG, "distributed.nanny.pre-spawn-environ": environ}),
                _Cluster(
                    n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0"
                ) as cluster,
                Client(cluster) as client,
            ):
                try:
                    yield client
                except KeyboardInterrupt:
                    _stop_at_once(started, others)
                    raise
        except KeyboardInterrupt:  # in the start-up, or after the stop above
            _stop_at_once(started, others)
            raise


def _stop_at_once(clusters: list[Any], others: set) -> None:
    """Stop local Dask clusters now (Ctrl-C / SIGTERM): kill their worker processes (the
    children started since, not ``others``; a graceful close waits for the running tasks:
    seconds), then close each cluster with a short timeout (0.25 s); Dask's exit hook is
    told to leave them alone. Dask's, Tornado's and asyncio's loggers are silenced first
    (:func:`_silence_dask`): the command ends, and a nanny whose worker is killed while it
    starts fails in Dask's loop thread ("Task exception was never retrieved … Nanny failed
    to start"), which printed on the terminal after the one line when its task was collected
    at exit. Never raises."""
    import multiprocessing

    _silence_dask()
    for cluster in clusters:
        cluster.shutdown_on_close = False  # distributed's atexit close_clusters skips it
    for child in set(multiprocessing.active_children()) - others:  # the nannies' workers
        with contextlib.suppress(Exception):
            child.kill()
    for cluster in clusters:
        if getattr(cluster, "status", None) is not None and cluster.status.name != "closed":
            with contextlib.suppress(BaseException):
                cluster.close(timeout=0.25)  # starting up, it would wait for its workers


class ProgressBar:
    """Rich progress over completed runs with ok / diverged / error counts (or nothing)."""

    def __init__(self, total: int, name: str, stream: Any):
        self.total, self.name, self.stream = total, name, stream
        self.enabled = bool(stream)
        self.counts = {"ok": 0, "diverged": 0, "error": 0}

    def __enter__(self) -> ProgressBar:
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
            if exc[0] is not None and issubclass(exc[0], KeyboardInterrupt):
                self.bar.live.transient = True  # interrupted: the one line, not the bar
            self.bar.stop()


@contextlib.contextmanager
def dask_output_to(log: Path) -> Iterator[Any]:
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
        except BaseException:  # an interrupt, or what the clusters' exits raised after one
            if received() is not None:  # the command ends: Dask's loop thread, still
                _silence_dask()  # closing its connections, must not print on the terminal
            raise
        finally:
            with contextlib.suppress(Exception):
                sys.stderr.flush()
            terminal.close()
            os.dup2(saved, 2)
            os.close(saved)


def _silence_dask() -> None:
    """Disable the loggers of Dask, Tornado and asyncio and their children (a child logs
    through its parent's handlers even when the parent is disabled)."""
    import logging

    prefixes = ("distributed", "tornado", "asyncio")
    names = [*prefixes, *logging.root.manager.loggerDict]
    for name in names:
        if name.split(".")[0] in prefixes:
            logging.getLogger(name).disabled = True
