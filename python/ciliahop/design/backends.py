"""Where batches of runs execute: in this process (the core's thread pool, all cores) or on a
Dask distributed cluster (an existing scheduler, or a local cluster started here).

A batch is one call of `run_batch`: a few hundred parameter sets through `simulate_batch`,
returning only their statuses and metrics, so that what travels back is small. Both back ends
yield results as they complete and keep a bounded number of batches in flight, so that a sweep
of millions of runs holds only a window of them in memory.
"""

from __future__ import annotations

import logging
import math
import os
import uuid
import warnings
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from typing import Any, Self

from ..config import Params, load_params
from ..errors import CiliahopError, ConfigError

__all__ = [
    "Backend",
    "BackendError",
    "DaskBackend",
    "InProcessBackend",
    "RunOutcome",
    "gait_batch",
    "make_backend",
    "map_runs",
    "run_batch",
]

DEFAULT_CONNECT_TIMEOUT_S = 10.0
DEFAULT_BATCH_SIZE = 256
"""Runs per batch (one Dask task) unless the caller gives its own (`--batch-size`)."""

# (status, error message or None, metric values in the requested order; None unless ok)
RunOutcome = tuple[str, str | None, list[float | int | None]]


class BackendError(CiliahopError):
    """The execution back end failed: a scheduler that cannot be reached, no workers, a batch
    that raised or kept killing its workers."""


def run_batch(
    base: Mapping[str, Any],
    overrides_list: Sequence[Mapping[str, Any]],
    duration_s: float | None,
    rate_hz: float,
    metrics: Sequence[str],
    max_wall_s: float | None = None,
) -> list[RunOutcome]:
    """Simulate each override dict over `base` (a nested parameter dict) and keep `metrics`.

    A point the config refuses (eq. 7's μ0·|tanφ| ≥ 1, a list of the wrong length) is status
    "invalid" with the config's message; a run that fails numerically is "failed" with the
    core's kind and message (a run over `max_wall_s` of wall time: "WallTimeBudget"). Neither
    stops the batch. Runs on any worker: it takes and returns plain data only."""
    from ..api import simulate_batch

    assert duration_s is not None, "a transient run needs its duration"
    params = load_params(preset=None, config=dict(base))
    outcomes: list[RunOutcome | None] = [None] * len(overrides_list)
    valid: list[tuple[int, Params]] = []
    for i, overrides in enumerate(overrides_list):
        try:
            valid.append((i, params.with_overrides(overrides)))
        except ConfigError as err:
            outcomes[i] = ("invalid", str(err), [None] * len(metrics))
    try:
        results = simulate_batch(
            [p for _, p in valid],
            duration_s,
            preset=None,
            rate_hz=rate_hz,
            keep_samples=False,
            max_wall_s=max_wall_s,
        )
    except ConfigError:
        # the core refused one entry (its own checks, behind config's): isolate it
        results = []
        for i, p in valid:
            try:
                results.extend(
                    simulate_batch(
                        [p],
                        duration_s,
                        preset=None,
                        rate_hz=rate_hz,
                        keep_samples=False,
                        max_wall_s=max_wall_s,
                    )
                )
            except ConfigError as err:
                outcomes[i] = ("invalid", str(err), [None] * len(metrics))
        valid = [(i, p) for i, p in valid if outcomes[i] is None]
    for (i, _), result in zip(valid, results, strict=True):
        if result.ok:
            values = [_metric(result.summary.get(m)) for m in metrics]
            outcomes[i] = ("ok", None, values)
        else:
            error = result.error or {}
            message = f"{error.get('kind', 'Failed')}: {error.get('message', '')}"
            outcomes[i] = ("failed", message, [None] * len(metrics))
    return [o for o in outcomes if o is not None]


def gait_batch(
    base: Mapping[str, Any],
    overrides_list: Sequence[Mapping[str, Any]],
    duration_s: float | None,
    rate_hz: float,
    metrics: Sequence[str],
    max_wall_s: float | None = None,
) -> list[RunOutcome]:
    """The steady gait of each override dict over `base` (`mode = "steady"`), with `metrics`
    from `ciliahop.gait.GAIT_METRICS`. A point without a periodic gait is status "no_gait"
    with the solver's reason and its long-run figures; a point the config refuses is
    "invalid"; one whose search fails numerically is "failed". Same signature and plain data
    as `run_batch` (`duration_s` and `max_wall_s` unused)."""
    from ..errors import SimulationError
    from ..gait import steady_gait

    del duration_s, rate_hz, max_wall_s
    params = load_params(preset=None, config=dict(base))
    outcomes: list[RunOutcome] = []
    for overrides in overrides_list:
        try:
            gait = steady_gait(preset=None, config=params.with_overrides(overrides))
        except ConfigError as err:
            outcomes.append(("invalid", str(err), [None] * len(metrics)))
            continue
        except SimulationError as err:
            outcomes.append(("failed", f"{err.kind}: {err}", [None] * len(metrics)))
            continue
        figures = gait.metrics()
        values = [_metric(figures.get(m)) for m in metrics]
        outcomes.append(("ok", None, values) if gait.found else ("no_gait", gait.reason, values))
    return outcomes


def _metric(value: Any) -> float | int | None:
    if value is None:
        return None
    if isinstance(value, int) and not isinstance(value, bool):
        return value
    return float(value)  # NaN stays NaN (energy per metre without displacement)


Task = tuple[str, tuple[Any, ...]]


class Backend:
    """Runs tasks `(tag, args)` as `fn(*args)` and yields `(tag, result)` as each completes."""

    #: batches worth running at once to keep every core busy (for splitting small jobs)
    parallel_batches: int = 1

    def imap_unordered(
        self, fn: Callable[..., Any], tasks: Iterable[Task]
    ) -> Iterator[tuple[str, Any]]:
        raise NotImplementedError

    def describe(self) -> str:
        raise NotImplementedError

    def map_in_order(
        self, fn: Callable[..., Sequence[Any]], chunks: Sequence[Sequence[Any]], *args: Any
    ) -> list[Any]:
        """`fn(chunk, *args)` of every chunk, their items concatenated in the chunks' order."""
        prefix = f"{getattr(fn, '__name__', 'batch')}-{uuid.uuid4().hex[:12]}"
        tasks = ((f"{prefix}-{k}", (chunk, *args)) for k, chunk in enumerate(chunks))
        done = dict(self.imap_unordered(fn, tasks))
        return [item for k in range(len(chunks)) for item in done[f"{prefix}-{k}"]]

    def close(self) -> None:
        pass

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class InProcessBackend(Backend):
    """Batches in this process: each `simulate_batch` call spreads its runs over the core's
    rayon pool (RAYON_NUM_THREADS, or every core). Two batches are kept in flight so that the
    pool never idles while one batch's last runs finish and its results are written."""

    def __init__(self, *, in_flight: int = 2) -> None:
        self.in_flight = max(1, in_flight)
        self.parallel_batches = 1
        self._pool_instance: ThreadPoolExecutor | None = None

    @property
    def _pool(self) -> ThreadPoolExecutor:
        if self._pool_instance is None:
            self._pool_instance = ThreadPoolExecutor(
                max_workers=self.in_flight, thread_name_prefix="ciliahop"
            )
        return self._pool_instance

    def describe(self) -> str:
        threads = os.environ.get("RAYON_NUM_THREADS") or str(os.cpu_count() or 1)
        return f"in-process ({threads} threads)"

    def imap_unordered(
        self, fn: Callable[..., Any], tasks: Iterable[Task]
    ) -> Iterator[tuple[str, Any]]:
        pending: dict[Future[Any], str] = {}
        source = iter(tasks)
        try:
            for tag, args in source:
                pending[self._pool.submit(fn, *args)] = tag
                if len(pending) >= self.in_flight:
                    break
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    tag = pending.pop(future)
                    result = future.result()
                    for next_tag, args in source:
                        pending[self._pool.submit(fn, *args)] = next_tag
                        break
                    yield tag, result
        finally:
            for future in pending:
                future.cancel()

    def map_in_order(
        self, fn: Callable[..., Sequence[Any]], chunks: Sequence[Sequence[Any]], *args: Any
    ) -> list[Any]:
        """In the calling thread, one chunk after the other: each batch already spreads over
        every core, and Ctrl-C reaches the core's batch as it does `simulate_batch` called
        directly."""
        return [item for chunk in chunks for item in fn(chunk, *args)]

    def close(self) -> None:
        if self._pool_instance is not None:
            self._pool_instance.shutdown(wait=True, cancel_futures=True)


class DaskBackend(Backend):
    """Batches on a Dask distributed cluster.

    Give `address` (an existing scheduler, "tcp://host:port"), `cluster="local"` (a
    LocalCluster of `workers` single-threaded worker processes on this machine, each running
    the core on one thread), or a connected `client`. A worker that dies loses nothing: the
    scheduler runs its batches again elsewhere (a batch is retried on up to
    ``distributed.scheduler.allowed-failures`` workers)."""

    def __init__(
        self,
        address: str | None = None,
        *,
        cluster: str | None = None,
        client: Any = None,
        workers: int | None = None,
        connect_timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S,
    ) -> None:
        from distributed import Client

        self._own_client = client is None
        self._cluster: Any = None
        self.address = address
        if client is not None:
            self.client = client
            self.address = client.scheduler.address
        elif cluster is not None:
            if cluster != "local":
                raise BackendError(f'unknown cluster "{cluster}" (valid: "local")')
            from distributed import LocalCluster

            n = workers or os.cpu_count() or 1
            with warnings.catch_warnings():
                # the scheduler's HTTP routes move off a busy default port: harmless here
                warnings.filterwarnings("ignore", message="Port .* is already in use")
                self._cluster = LocalCluster(
                    n_workers=n,
                    threads_per_worker=1,
                    processes=True,
                    host="127.0.0.1",
                    dashboard_address=None,
                    # one core per worker process: the workers, not rayon, share the machine
                    env={"RAYON_NUM_THREADS": "1"},
                    silence_logs=logging.ERROR,
                )
            self.client = Client(self._cluster, set_as_default=False)
            self.address = self._cluster.scheduler_address
        else:
            if not address:
                raise BackendError("give a scheduler address (tcp://HOST:PORT) or a cluster")
            self.client = _connect(address, connect_timeout_s)
        try:
            self.client.wait_for_workers(1, timeout=connect_timeout_s)
        except (TimeoutError, OSError) as err:
            self.close()
            raise BackendError(
                f"the Dask scheduler at {self.address} has no workers (waited "
                f"{connect_timeout_s:g} s): start some with `dask worker {self.address}`"
            ) from err
        self._check_workers()
        self.parallel_batches = max(1, self._threads())

    def _check_workers(self) -> None:
        """Import ciliahop on every worker now: a worker without it is a clear error before
        the sweep, and the import is not paid inside the first batches."""
        from .. import __version__

        try:
            versions = self.client.run(_worker_version)
        except ModuleNotFoundError as err:
            self.close()
            raise BackendError(
                f"a Dask worker of {self.address} cannot import {err.name!r}: install ciliahop "
                "on every worker"
            ) from None
        other = {v for v in versions.values() if v != __version__}
        if other:
            logging.getLogger(__name__).warning(
                "Dask workers run ciliahop %s, this process %s",
                ", ".join(sorted(other)),
                __version__,
            )

    def _threads(self) -> int:
        return sum(int(n) for n in self.client.nthreads().values())

    def describe(self) -> str:
        kind = "local Dask cluster" if self._cluster is not None else "Dask scheduler"
        return f"{kind} at {self.address} ({self._threads()} worker threads)"

    def imap_unordered(
        self, fn: Callable[..., Any], tasks: Iterable[Task]
    ) -> Iterator[tuple[str, Any]]:
        from distributed import as_completed

        window = max(2 * self.parallel_batches, 4)
        source = iter(tasks)
        tags: dict[str, str] = {}
        futures: dict[str, Any] = {}

        def submit() -> Any:
            for tag, args in source:
                future = self.client.submit(fn, *args, key=f"ciliahop-{tag}", pure=False)
                tags[future.key] = tag
                futures[future.key] = future
                return future
            return None

        first = [f for f in (submit() for _ in range(window)) if f is not None]
        if not first:
            return
        stream = as_completed(first, loop=self.client.loop)
        try:
            for future in stream:
                tag = tags.pop(future.key)
                futures.pop(future.key, None)
                result = _result(future)
                future.release()
                following = submit()
                if following is not None:
                    stream.add(following)
                yield tag, result
        finally:
            if futures:
                self.client.cancel(list(futures.values()))

    def close(self) -> None:
        if self._own_client:
            self.client.close()
        if self._cluster is not None:
            self._cluster.close()


def _worker_version() -> str:
    from .. import __version__, api, gait  # noqa: F401  (the modules a batch needs)

    return __version__


def _connect(address: str, timeout_s: float) -> Any:
    from distributed import Client

    _check_scheduler(address, timeout_s)
    try:
        return Client(address, timeout=timeout_s, set_as_default=False)
    except Exception as err:
        raise BackendError(
            f"cannot connect to the Dask scheduler at {address} ({_reason(err)})"
        ) from None


def _check_scheduler(address: str, timeout_s: float) -> None:
    """Ask `address` who it is, within `timeout_s`: an unreachable or foreign server is a
    clear error here rather than a hang (or a half-made Client) later."""
    import asyncio

    from distributed.comm import parse_address
    from distributed.comm.addressing import parse_host_port
    from distributed.core import rpc

    try:
        scheme, location = parse_address(address)
        if scheme in ("tcp", "tls"):
            parse_host_port(location)
    except (ValueError, TypeError) as err:
        raise BackendError(
            f'"{address}" is not a scheduler address ({_reason(err)}); give tcp://HOST:PORT'
        ) from None

    async def identity() -> Any:
        remote = rpc(address, timeout=timeout_s)
        try:
            return await asyncio.wait_for(remote.identity(), timeout_s)
        finally:
            await remote.close_rpc()

    unreachable = f"cannot reach the Dask scheduler at {address} within {timeout_s:g} s"
    hint = "check the address, or start one with `dask scheduler` (or use --cluster local)"
    try:
        info = asyncio.run(identity())
    except (OSError, TimeoutError) as err:
        raise BackendError(f"{unreachable} ({_reason(err)}); {hint}") from None
    except Exception as err:
        raise BackendError(
            f"{address} answered but not as a Dask scheduler ({type(err).__name__}); {hint}"
        ) from None
    if not isinstance(info, dict) or info.get("type") != "Scheduler":
        kind = info.get("type") if isinstance(info, dict) else type(info).__name__
        raise BackendError(f"{address} is a Dask {kind}, not a scheduler; {hint}")


def _reason(err: BaseException) -> str:
    if isinstance(err, TimeoutError) and not str(err):
        return "no answer"
    text = " ".join(str(err).split())
    return text[:200] if text else type(err).__name__


def _result(future: Any) -> Any:
    from distributed.client import FutureCancelledError

    try:
        from distributed.scheduler import KilledWorker
    except ImportError:  # pragma: no cover - moved in some releases
        from distributed import KilledWorker
    try:
        return future.result()
    except KilledWorker as err:
        raise BackendError(
            f"a batch ({future.key}) was lost with every worker that ran it ({err}); a worker "
            "may be running out of memory, try a smaller --batch-size"
        ) from None
    except FutureCancelledError:
        raise BackendError(f"a batch ({future.key}) was cancelled by the scheduler") from None
    except CiliahopError:
        raise
    except ModuleNotFoundError as err:
        raise BackendError(
            f"a Dask worker cannot import {err.name!r}: install ciliahop on every worker"
        ) from None
    except Exception as err:
        raise BackendError(
            f"a batch ({future.key}) failed on a Dask worker: {type(err).__name__}: {err}"
        ) from None


def make_backend(
    *,
    scheduler: str | None = None,
    cluster: str | None = None,
    workers: int | None = None,
    connect_timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S,
) -> Backend:
    """The back end the command-line options name: in-process unless a scheduler address or
    a cluster is given."""
    if scheduler is not None and cluster is not None:
        raise BackendError("give --scheduler or --cluster, not both")
    if scheduler is None and cluster is None:
        return InProcessBackend()
    return DaskBackend(
        scheduler, cluster=cluster, workers=workers, connect_timeout_s=connect_timeout_s
    )


def map_runs(
    backend: Backend | None,
    fn: Callable[..., Sequence[Any]],
    items: Sequence[Any],
    *args: Any,
    batch_size: int = DEFAULT_BATCH_SIZE,
) -> list[Any]:
    """`fn(chunk, *args)` over `items` split into batches for `backend` (in this process when
    None), one output per item in the items' order. `fn` is a module-level function taking
    and returning picklable data, so that it runs on any Dask worker."""
    if backend is None:
        backend = InProcessBackend()
    size = split_batches(len(items), batch_size, backend.parallel_batches)
    chunks = [list(items[i : i + size]) for i in range(0, len(items), size)]
    return backend.map_in_order(fn, chunks, *args)


def split_batches(count: int, batch_size: int, parallel: int) -> int:
    """The batch size for `count` runs: at most `batch_size`, and small enough that `parallel`
    workers all get one."""
    if count <= 0:
        return max(1, batch_size)
    return max(1, min(batch_size, math.ceil(count / max(1, parallel))))
