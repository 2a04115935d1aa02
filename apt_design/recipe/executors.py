"""Where a sweep's trials run: here, in local processes, or on a Dask distributed cluster.

:func:`map_tasks` runs ``fn(task)`` for every task and returns the results in task order, calling
``on_result`` as each finishes (for progress). Local processes are the default (no server:
``concurrent.futures`` with the forkserver start method, so workers start from a clean, preloaded
process); a pool broken by a killed worker is replaced and the unfinished tasks resubmitted. With a
scheduler address the tasks go to that cluster's workers (``dask scheduler`` and ``dask worker``);
Dask reruns a task whose worker died on another worker.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Callable, Sequence

from ..errors import ConfigError

__all__ = ["map_tasks", "default_jobs", "check_scheduler", "probe_scheduler", "POOL_RESTARTS", "HANDSHAKE_TIMEOUT_S"]

POOL_RESTARTS = 3
"""How many times a local pool broken by a dead worker is replaced before the sweep gives up."""


def default_jobs() -> int:
    """The cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def map_tasks(fn: Callable, tasks: Sequence, *, jobs: int | None = None, scheduler: str | None = None,
              on_result: Callable | None = None, on_error: Callable | None = None) -> list:
    """``[fn(t) for t in tasks]``, run in parallel; ``on_result(i, result)`` as each finishes and
    ``on_error(i, exc) -> result`` for a task that raised (default: re-raise).

    Examples
    --------
    >>> map_tasks(abs, [-1, 2, -3], jobs=1)
    [1, 2, 3]
    """
    if jobs is not None and (isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1):
        raise ConfigError(f"--jobs must be a positive integer, got {jobs!r}", field="--jobs")
    if not tasks:
        return []
    done = on_result or (lambda i, r: None)
    if scheduler:
        return _on_dask(fn, tasks, scheduler, done, on_error)
    jobs = min(jobs or default_jobs(), len(tasks))
    if jobs == 1:
        return _serial(fn, tasks, done, on_error)
    return _in_processes(fn, tasks, jobs, done, on_error)


def _settle(i, call, on_error):
    try:
        return call()
    except (KeyboardInterrupt, SystemExit, BrokenProcessPool):
        raise
    except Exception as exc:
        if on_error is None:
            raise
        return on_error(i, exc)


def _serial(fn, tasks, done, on_error) -> list:
    out = []
    for i, t in enumerate(tasks):
        out.append(_settle(i, lambda: fn(t), on_error))
        done(i, out[-1])
    return out


def _context():
    if sys.platform.startswith("linux"):
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(["apt_design.recipe.trials"])  # workers fork from a process that imported it
        return ctx
    return multiprocessing.get_context("spawn")


def _in_processes(fn, tasks, jobs, done, on_error) -> list:
    results: dict = {}
    for _attempt in range(POOL_RESTARTS + 1):
        todo = [i for i in range(len(tasks)) if i not in results]
        if not todo:
            break
        pool = ProcessPoolExecutor(max_workers=min(jobs, len(todo)), mp_context=_context())
        try:
            futs = {pool.submit(fn, tasks[i]): i for i in todo}
            pending = set(futs)
            while pending:
                finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                for f in finished:
                    i = futs[f]
                    results[i] = _settle(i, f.result, on_error)
                    done(i, results[i])
        except BrokenProcessPool:
            pool.shutdown(wait=True, cancel_futures=True)
            continue  # a worker died (killed, out of memory): a new pool reruns what had not finished
        except BaseException:  # interrupted (Ctrl-C, SIGTERM): stop the workers now, the run resumes later
            for proc in list(getattr(pool, "_processes", {}).values()):
                proc.terminate()
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        pool.shutdown(wait=True)
    if len(results) < len(tasks):
        raise ConfigError(f"the local worker processes died {POOL_RESTARTS + 1} times; {len(tasks) - len(results)} "
                          "trials did not run: out of memory (try fewer --jobs), killed, or a script calling "
                          "run_recipe without `if __name__ == \"__main__\":` (each worker imports the script)",
                          field="--jobs")
    return [results[i] for i in range(len(tasks))]


HANDSHAKE_TIMEOUT_S = 5.0  # a Dask scheduler greets a new connection at once; 5 s covers a slow network
_DASK_GREETING = b"pickle-protocol"  # a key of the handshake a Dask comm sends first (msgpack, distributed >= 2021)


def probe_scheduler(address: str, timeout: float = HANDSHAKE_TIMEOUT_S) -> None:
    """Refuse (one line) a ``tcp://HOST:PORT`` whose peer is unreachable or does not greet like a Dask scheduler.

    A scheduler sends its handshake as soon as a connection opens; anything else (an HTTP server, a listener
    that never answers) is refused within ``timeout`` instead of letting the client wait forever.
    """
    import socket
    from urllib.parse import urlsplit

    if not address.startswith("tcp://"):
        return  # tls:// and in-process addresses: the client's own timeout applies
    try:
        u = urlsplit(address)
        host, port = u.hostname, u.port
    except ValueError:
        host = port = None
    if not host or not port:
        raise ConfigError(f"{address!r} is not tcp://HOST:PORT", field="--scheduler")
    hint = "start one with `dask scheduler` and give its tcp://HOST:PORT"
    try:
        with socket.create_connection((host, port), timeout=timeout) as sock:
            sock.settimeout(timeout)
            greeting = b""
            while _DASK_GREETING not in greeting and len(greeting) < 4096:
                chunk = sock.recv(4096)
                if not chunk:
                    break
                greeting += chunk
    except socket.timeout:
        raise ConfigError(f"the peer at {address} accepted but sent no Dask handshake in {timeout:g} s: it is not a "
                          f"Dask scheduler; {hint}", field="--scheduler") from None
    except OSError as exc:
        raise ConfigError(f"cannot reach the Dask scheduler at {address} ({exc.strerror or exc}); {hint}",
                          field="--scheduler") from None
    if _DASK_GREETING not in greeting:
        raise ConfigError(f"the peer at {address} is not a Dask scheduler (it answered {greeting[:24]!r}); {hint}",
                          field="--scheduler")


def _client(scheduler: str):
    probe_scheduler(scheduler)
    try:
        from distributed import Client
    except ImportError:  # pragma: no cover - distributed is a dependency
        raise ConfigError("--scheduler needs dask distributed (pip install 'dask[distributed]')",
                          field="--scheduler") from None
    try:
        return Client(scheduler, timeout="10s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise ConfigError(f"cannot reach the Dask scheduler at {scheduler} ({type(exc).__name__}: {exc}); start "
                          "one with `dask scheduler` and workers with `dask worker ADDRESS`",
                          field="--scheduler") from None


def check_scheduler(scheduler: str) -> int:
    """Connect to the scheduler (refused in one line when unreachable); returns its worker count."""
    client = _client(scheduler)
    try:
        return len(client.scheduler_info().get("workers", {}))
    finally:
        client.close()


def _on_dask(fn, tasks, scheduler, done, on_error) -> list:
    from distributed import as_completed

    client = _client(scheduler)
    results: dict = {}
    try:
        futs = client.map(fn, list(tasks), pure=False)
        index = {f.key: i for i, f in enumerate(futs)}
        for f in as_completed(futs):
            i = index[f.key]
            results[i] = _settle(i, f.result, on_error)
            done(i, results[i])
    finally:
        client.close()
    return [results[i] for i in range(len(tasks))]
