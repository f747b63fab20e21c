"""The Dask cluster of a sweep: a scheduler checked before the client is made, a local cluster
whose workers stay out of Ctrl-C, and a quiet shutdown.

`connect` asks the address itself, within `CONNECT_TIMEOUT_S` in all, before it makes a
``distributed.Client``: the client's own timeout does not cover a peer that accepts the
connection and then says nothing (an HTTP port, say), a peer that sends anything else fails
deep in Dask's deserialisation (a ``MemoryError`` for a frame of 2.8 EiB), and a client whose
start failed prints a ``Client.__del__`` traceback 10 s later. Every such address is an
`InputError` of one line here, and no client is made for it.

`local_client` starts the worker processes with SIGINT blocked (a mask they inherit): a
terminal's Ctrl-C reaches the whole process group, and the workers would each print a
traceback; only the sweep's own process sees it, and closes the cluster (`close`). A Ctrl-C
during the few seconds the cluster starts is acted on once it has started.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import os
import signal
import socket
import threading
import time
from collections.abc import Callable, Iterator

from ..errors import InputError

POLL_S = 0.05
"""How often a wait on Dask looks whether its work is done (and whether Ctrl-C came) [s]."""

CONNECT_TIMEOUT_S = 5.0
"""The longest wait for a scheduler given by its address, from the first try to its answer [s]."""

_DASK_LOGGERS = ("distributed", "tornado", "bokeh", "asyncio")


def _bad_address(address: str, reason: str) -> InputError:
    return InputError(f"--scheduler {address}: {reason}")


async def _identity(address: str, timeout: float) -> dict:
    """The answer of ``address`` to Dask's handshake and ``identity`` request."""
    from distributed.comm import connect as comm_connect

    comm = await comm_connect(address, timeout=timeout)
    try:
        await comm.write({"op": "identity", "reply": True})
        return await comm.read()
    finally:
        comm.abort()


def check_scheduler(address: str, timeout: float = CONNECT_TIMEOUT_S) -> None:
    """Check that a Dask scheduler answers at ``address`` within ``timeout`` seconds.

    Raises:
        InputError: the address is malformed, nothing listens there, its host is unknown, it
            does not answer in time, or what answers is not a Dask scheduler.
    """
    from distributed.comm.addressing import parse_address, parse_host_port

    started = time.monotonic()
    try:
        scheme, location = parse_address(address)
        host, port = parse_host_port(location) if scheme == "tcp" else (None, None)
    except (ValueError, TypeError) as error:
        raise _bad_address(address, f"not an address tcp://HOST:PORT ({error})") from None
    if scheme == "tcp":  # a refusal or an unknown host is an answer: no need to wait for it
        try:
            socket.create_connection((host, port), timeout=timeout).close()
        except ConnectionRefusedError:
            raise _bad_address(address, "nothing listens there (connection refused)") from None
        except socket.gaierror as error:
            raise _bad_address(address, f"unknown host {host!r} ({error.strerror})") from None
        except TimeoutError:
            raise _bad_address(address, f"no answer within {timeout:g} s") from None
        except OSError as error:
            raise _bad_address(address, f"cannot connect ({error.strerror or error})") from None
    left = max(0.1, timeout - (time.monotonic() - started))
    try:
        answer = _in_own_loop(_identity(address, left), left)
    except (TimeoutError, asyncio.TimeoutError):
        raise _bad_address(
            address, f"no Dask scheduler answers within {timeout:g} s (something else listens?)"
        ) from None
    except Exception as error:  # noqa: BLE001 - whatever a peer that is not Dask makes it raise
        raise _bad_address(
            address, f"not a Dask scheduler ({type(error).__name__}: {_short(error)})"
        ) from None
    kind = answer.get("type") if isinstance(answer, dict) else None
    if kind != "Scheduler":
        raise _bad_address(address, f"a Dask {kind or 'peer'} answers there, not a scheduler")


def _in_own_loop(coroutine, timeout: float):
    """Run ``coroutine`` for at most ``timeout`` seconds on an event loop of its own, in a
    thread (the caller's thread may run a loop already, as in a notebook)."""
    outcome: dict = {}

    def run() -> None:
        try:
            outcome["value"] = asyncio.run(asyncio.wait_for(coroutine, timeout))
        except BaseException as error:  # noqa: BLE001 - raised again in the caller's thread
            outcome["error"] = error

    thread = threading.Thread(target=run, name="bimanual-scheduler-check", daemon=True)
    thread.start()
    thread.join(timeout + 5.0)
    if "error" in outcome:
        raise outcome["error"]
    if "value" not in outcome:
        raise TimeoutError
    return outcome["value"]


def _short(error: BaseException) -> str:
    text = " ".join(str(error).split())
    return text if len(text) <= 120 else text[:117] + "..."


def connect(address: str, timeout: float = CONNECT_TIMEOUT_S):
    """A Dask client of the scheduler at ``address`` (checked first by `check_scheduler`)."""
    from distributed import Client

    check_scheduler(address, timeout)
    try:
        return Client(address, timeout=f"{timeout}s", set_as_default=False)
    except (OSError, ValueError) as error:  # gone between the check and the client
        raise _bad_address(address, f"the scheduler stopped answering ({_short(error)})") from None


@contextlib.contextmanager
def _sigint_blocked() -> Iterator[None]:
    """SIGINT blocked in this thread (and the threads and processes it starts meanwhile); a
    Ctrl-C that comes meanwhile is delivered when the block ends."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    # multiprocessing unblocks SIGINT in the thread that launches its resource tracker (after
    # blocking it for the tracker): launched here first, it leaves the mask alone later
    from multiprocessing import resource_tracker

    resource_tracker.ensure_running()
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def local_client(workers: int):
    """A `LocalCluster` of ``workers`` processes with one thread each, and its client.

    The workers (and the cluster's event loop thread, which starts the workers that replace
    dead ones) keep SIGINT blocked: Ctrl-C interrupts the sweep's own process only.
    """
    from distributed import Client, LocalCluster

    if not (isinstance(workers, int) and not isinstance(workers, bool) and workers >= 1):
        raise InputError(f"--workers must be a positive integer, got {workers!r}")
    with _sigint_blocked():
        cluster = LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            scheduler_kwargs={"dashboard_address": ":0"},  # its HTTP server on any free port
            silence_logs=logging.ERROR,
        )
        client = Client(cluster, set_as_default=False)
    return client, cluster


def wait_polling(future, stop: Callable[[], bool]) -> None:
    """Return once the Dask ``future`` is done; `KeyboardInterrupt` at the first poll (every
    `POLL_S`) where ``stop()`` is true, as a Ctrl-C recorded by ``watch_sigint(defer=True)``."""
    while not future.done():
        if stop():
            raise KeyboardInterrupt
        time.sleep(POLL_S)


@contextlib.contextmanager
def dask_silenced() -> Iterator[None]:
    """No log record of Dask (or of its Tornado and asyncio loops) within the block."""
    loggers = [logging.getLogger(name) for name in _DASK_LOGGERS]
    loggers += [
        logging.getLogger(name)
        for name in list(logging.root.manager.loggerDict)
        if name.split(".")[0] in _DASK_LOGGERS
    ]
    levels = [(logger, logger.level) for logger in loggers]
    for logger in loggers:
        logger.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        for logger, level in levels:
            logger.setLevel(level)


def close(client, cluster, interrupted: bool) -> None:
    """Close a client and a local cluster the sweep made (either may be ``None``).

    After an interrupt, without a word from Dask, and at once: the cluster's worker processes
    are terminated first (SIGTERM, by their pids), since a worker in the middle of a solve
    answers no request to close, and the cluster would wait 4 s for each.
    """
    quiet = dask_silenced() if interrupted else contextlib.nullcontext()
    with quiet:
        if client is not None:
            client.close()
        if cluster is not None:
            if interrupted:
                _terminate_workers(cluster)
            cluster.close()


def _terminate_workers(cluster) -> None:
    for nanny in list(getattr(cluster, "workers", {}).values()):
        process = getattr(getattr(nanny, "process", None), "process", None)  # Nanny's child
        pid = getattr(process, "pid", None)
        if pid:
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGTERM)
