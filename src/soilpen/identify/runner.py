"""Run many independent simulations through Dask, with a digest cache and resume.

The identification of paper section 1 (DESIGN section 6) needs many forward runs (reversed
experiments at several velocities, repeated for each trial slope of the yield curve and for
the ends of the confidence intervals), each lasting seconds to minutes. This module is the
execution layer only; what a run computes is the business of ``func``.

A run is described by a JSON-able dict ``spec``; its identity is
:func:`soilpen.io.results.input_digest` of it. Finished runs live in a cache folder (layout in
``docs/runner.md``)::

    cache_dir/
      <digest>/
        spec.json      the spec, written before the run starts
        ...            whatever func writes into the folder it is given
        result.json    written LAST, atomically: the run is finished iff this file exists

Execution: a ``LocalCluster`` of worker processes started for one :func:`run_many` call (one
task thread per worker; each run is given the cores no other run in flight uses, as numba
threads: :func:`local_worker_env`), an existing cluster given by its scheduler address (one
numba thread per worker, :data:`WORKER_ENV`), or an in-process loop for tests and debugging.

dask and rich are imported inside the functions that need them, so that importing soilpen
stays cheap.
"""

from __future__ import annotations

import collections
import contextlib
import heapq
import itertools
import json
import logging
import math
import os
import shutil
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from soilpen.errors import ConfigError, DataError, RunInterruptedError, SimulationError
from soilpen.io.results import (
    atomic_write_text,
    canonical_json,
    input_digest,
    provenance,
    to_jsonable,
)
from soilpen.progress_lines import ProgressLines

__all__ = [
    "RESULT_FILE",
    "SPEC_FILE",
    "SYNCHRONOUS",
    "WORKER_ENV",
    "ProgressCallback",
    "RunCache",
    "RunError",
    "local_cores",
    "local_worker_env",
    "rich_run_progress",
    "run_adaptive",
    "run_many",
    "shared_scheduler",
]

logger = logging.getLogger(__name__)

SPEC_FILE = "spec.json"
RESULT_FILE = "result.json"
#: ``scheduler_address`` value that selects the in-process loop (no Dask at all).
SYNCHRONOUS = "synchronous"

#: Environment the workers of a cluster started elsewhere (``scheduler_address``) should have,
#: and that the local cluster's have where numba's OpenMP layer cannot load: one process with
#: one task thread and one numba thread. A numba kernel that spawned a thread per core inside
#: each of them would oversubscribe the machine (2 workers x 2 numba threads on 2 cores), and
#: numba's default OpenMP layer, its threads spinning, stalls badly when cores are shared (see
#: tests/conftest.py). NUMBA_NUM_THREADS is read when numba is first imported, which in a
#: worker happens only when the first task is unpickled, after the Nanny has applied this
#: environment.
WORKER_ENV: dict[str, str] = {
    "NUMBA_NUM_THREADS": "1",
    "NUMBA_THREADING_LAYER": "workqueue",
    "OMP_NUM_THREADS": "1",
}

#: Addresses of the local clusters :func:`shared_scheduler` started and that are still up:
#: their workers have :func:`local_worker_env`, so their runs get elastic threads.
_LOCAL_SCHEDULERS: set[str] = set()


def local_cores() -> int:
    """Cores this process may run on (its CPU affinity; the CPU count where that is unknown)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # not Linux
        return max(1, os.cpu_count() or 1)


def _openmp_layer_loads() -> bool:
    """Whether numba's OpenMP threading layer loads here (it needs the system's libgomp)."""
    try:
        import numba.np.ufunc.omppool  # noqa: F401  # loads the library, starts no thread
    except Exception:  # an ImportError, or an OSError from the loader
        return False
    return True


def local_worker_env() -> dict[str, str]:
    """Environment of the workers of the local cluster: **elastic threads** where numba's
    OpenMP layer loads, else :data:`WORKER_ENV`.

    Elastic: NUMBA_NUM_THREADS the cores, the OpenMP layer with passive waiting
    (``OMP_WAIT_POLICY=PASSIVE``: an idle thread sleeps instead of spinning), and each run
    given ``cores // runs in flight`` threads when it starts (:func:`_execute`) and whenever
    the runs in flight change (:class:`_ThreadShares`, :data:`THREADS_FILE`). An
    identification's sequential searches leave one of two workers idle for a third of the time
    (docs/identification.md); a run alone then takes both cores, 1.78 times as fast, to the
    same bit (the solver's results do not depend on its thread count). Two runs of two threads
    each on two cores cost 3 % more than two of one thread each, a run of two threads beside one
    of one thread nothing measurable (docs/runner.md, "Threads of a run")."""
    if not _openmp_layer_loads():
        return dict(WORKER_ENV)
    return {"NUMBA_NUM_THREADS": str(local_cores()), "NUMBA_THREADING_LAYER": "omp",
            "OMP_WAIT_POLICY": "PASSIVE", "OMP_NUM_THREADS": "1"}


def _elastic_cores(env: Mapping[str, str]) -> int | None:
    """The cores shared out among a local cluster's runs with ``env``, None for one thread each."""
    cores = int(env.get("NUMBA_NUM_THREADS", "1"))
    return cores if cores > 1 else None


def _run_threads(cores: int | None, in_flight: int) -> int | None:
    """Numba threads of each run while ``in_flight`` runs are running."""
    return None if cores is None else max(1, cores // max(1, in_flight))


#: File in a running run's folder that tells it its numba threads (elastic threads): written
#: by the caller when the runs in flight change, read by the run's solver every
#: ``stepper.THREAD_POLL_CYCLES`` cycles, removed when the run is handed over.
THREADS_FILE = ".numba_threads"


def _read_threads(path: Path) -> int | None:
    """The thread count in ``path``, None if there is none (yet) or it cannot be read."""
    try:
        return int(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


class _ThreadShares:
    """The caller's side of elastic threads: ``cores // runs in flight`` written to the
    :data:`THREADS_FILE` of every run in flight whenever that changes. No-op for None cores."""

    def __init__(self, cores: int | None, cache: RunCache) -> None:
        self.cores = cores
        self.cache = cache
        self.told: dict[str, int] = {}

    def started(self, digest: str, threads: int | None) -> None:
        if threads is not None:
            self.told[digest] = threads

    def share(self, digests: Sequence[str], in_flight: int) -> None:
        threads = _run_threads(self.cores, in_flight)
        if threads is None:
            return
        for digest in digests:
            if self.told.get(digest) != threads:
                with contextlib.suppress(OSError):  # a hint: the run goes on without it
                    atomic_write_text(self.cache.root / digest / THREADS_FILE, str(threads))
                self.told[digest] = threads

    def done(self, digest: str) -> None:
        if self.told.pop(digest, None) is not None:
            with contextlib.suppress(OSError):
                (self.cache.root / digest / THREADS_FILE).unlink(missing_ok=True)

#: ``progress(done, running, total, message)``: runs finished (cached ones included), runs in
#: flight (an estimate on a cluster: min(remaining, worker threads)), unique runs in all, text.
ProgressCallback = Callable[[int, int, int, str], None]


class RunError(SimulationError):
    """A run of :func:`run_many` failed.

    The message names the digest, the run folder and the original error (type and message);
    the original exception is chained as ``__cause__``. If it was itself a
    :class:`~soilpen.errors.SimulationError`, its ``cycle``, ``time_s``, ``cell`` and
    ``position_m`` are copied.

    Attributes
    ----------
    digest : str
        SHA-256 digest of the failed spec.
    run_dir : pathlib.Path
        Its run folder (left without ``result.json``, so it is redone next time).
    failures : list of (str, str)
        (digest, message) of every failed run of the call (one unless ``keep_going``).
    """

    def __init__(self, message: str, *, digest: str, run_dir: Path,
                 failures: list[tuple[str, str]] | None = None,
                 original: BaseException | None = None) -> None:
        if isinstance(original, SimulationError):
            super().__init__(message, cycle=original.cycle, time_s=original.time_s,
                             cell=original.cell, position_m=original.position_m)
        else:
            super().__init__(message)
        self.digest = digest
        self.run_dir = run_dir
        self.failures = failures if failures is not None else [(digest, message)]


# --------------------------------------------------------------------------- the cache

def _plain_spec(spec: Any, where: str) -> dict[str, Any]:
    """The spec as plain JSON types (what ``spec.json`` holds and what ``func`` receives)."""
    if not isinstance(spec, Mapping):
        raise ConfigError(f"{where}: a run spec must be a mapping, got {type(spec).__name__}")
    # canonical_json rejects NaN/inf and non-JSON types with a ConfigError naming the key.
    try:
        return json.loads(canonical_json(spec))
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from exc


class RunCache:
    """Folder of finished runs, one sub-folder per run named by the digest of its spec.

    A run is finished iff ``root/<digest>/result.json`` exists. ``result.json`` is written
    atomically (:func:`soilpen.io.results.atomic_write_text`), last, so its presence means the
    run completed; a folder without it is the trace of an interrupted or failed run and is
    cleared before the run is redone.

    One :func:`run_many` call at a time per cache: two concurrent calls that share unfinished
    specs would clear each other's folders.

    Parameters
    ----------
    root : path-like
        Cache folder; created (with parents) if missing. Stored as an absolute path, because
        workers of a cluster may run in another working directory (on a cluster it must be on
        a file system the workers see under the same path).
    """

    def __init__(self, root: str | os.PathLike[str]) -> None:
        folder = Path(root).expanduser().resolve()
        if folder.exists() and not folder.is_dir():
            raise ConfigError(f"cache_dir: {folder} exists and is not a folder")
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ConfigError(f"cache_dir: cannot create {folder}: {exc.strerror or exc}"
                              ) from exc
        self.root = folder

    def __repr__(self) -> str:
        return f"RunCache({str(self.root)!r})"

    @staticmethod
    def digest(spec: Mapping[str, Any]) -> str:
        """SHA-256 hex digest of ``spec`` (:func:`soilpen.io.results.input_digest`)."""
        return input_digest(spec)

    def run_dir(self, spec: Mapping[str, Any]) -> Path:
        """Folder of the run ``spec`` (``root/<digest>``); not created here."""
        return self.root / self.digest(spec)

    def is_finished(self, spec: Mapping[str, Any]) -> bool:
        """True iff the run of ``spec`` has a ``result.json``."""
        return (self.run_dir(spec) / RESULT_FILE).is_file()

    def record(self, spec: Mapping[str, Any]) -> dict[str, Any] | None:
        """Full content of the run's ``result.json`` (``digest``, ``result``, ``elapsed_s``,
        ``provenance``), or ``None`` if the run is not finished.

        Raises
        ------
        DataError
            ``result.json`` exists but is not a JSON object of this layout, or belongs to
            another digest (a folder copied by hand).
        """
        digest = self.digest(spec)
        path = self.root / digest / RESULT_FILE
        try:
            text = path.read_text(encoding="utf-8")
        except FileNotFoundError:
            return None
        except (OSError, UnicodeDecodeError) as exc:
            raise DataError(f"{path}: cannot read: {exc}") from exc
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise DataError(f"{path}: line {exc.lineno}, column {exc.colno}: {exc.msg}"
                            ) from exc
        if not isinstance(data, dict) or not isinstance(data.get("result"), dict):
            raise DataError(f"{path}: expected a JSON object with a 'result' object")
        if data.get("digest") != digest:
            raise DataError(f"{path}: key 'digest' is {data.get('digest')!r}, "
                            f"but the folder is {digest}")
        return data

    def get(self, spec: Mapping[str, Any]) -> dict[str, Any] | None:
        """Result of the finished run ``spec`` (the dict ``func`` returned, as JSON: tuples
        became lists, NaN and inf became ``None``), or ``None`` if it is not finished."""
        data = self.record(spec)
        return None if data is None else data["result"]

    def prepare(self, spec: Mapping[str, Any]) -> Path:
        """Make an empty run folder for ``spec`` holding only ``spec.json``.

        A left-over folder of an unfinished run is removed first, so that ``func`` never
        sees files of an interrupted attempt. Never call it for a finished run.

        Returns
        -------
        pathlib.Path
            The run folder.
        """
        plain = _plain_spec(spec, "spec")
        folder = self.run_dir(plain)
        if (folder / RESULT_FILE).exists():
            raise SimulationError(f"run {folder.name}: already finished in {folder}; "
                                  "refusing to clear it")
        if folder.exists():
            logger.info("clearing unfinished run folder %s", folder)
            shutil.rmtree(folder)
        folder.mkdir()
        text = json.dumps(plain, indent=2, sort_keys=True, ensure_ascii=False) + "\n"
        atomic_write_text(folder / SPEC_FILE, text)
        return folder

    def store(self, spec: Mapping[str, Any], result: Mapping[str, Any], *,
              elapsed_s: float | None = None,
              run_provenance: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """Write ``result.json`` of ``spec`` atomically; the run is finished from now on.

        Parameters
        ----------
        spec : mapping
            The run's spec.
        result : mapping
            What ``func`` returned; NaN and +-inf are written as ``null``.
        elapsed_s : float, optional
            Wall-clock time of the run in s (>= 0).
        run_provenance : mapping, optional
            :func:`soilpen.io.results.provenance` of the process that ran it (default: this
            one).

        Returns
        -------
        dict
            The stored result, as :meth:`get` will return it.
        """
        if not isinstance(result, Mapping):
            raise ConfigError(f"result: a run must return a dict, got {type(result).__name__}")
        payload = {
            "digest": self.digest(spec),
            "result": to_jsonable(result, nonfinite="null", where="result"),
            "elapsed_s": elapsed_s,
            "provenance": to_jsonable(run_provenance if run_provenance is not None
                                      else provenance(), nonfinite="null"),
        }
        folder = self.run_dir(spec)
        folder.mkdir(exist_ok=True)
        atomic_write_text(folder / RESULT_FILE,
                          json.dumps(payload, indent=2, ensure_ascii=False,
                                     allow_nan=False) + "\n")
        return payload["result"]


# --------------------------------------------------------------------------- worker side

def _execute(func: Callable[[dict[str, Any], Path], Mapping[str, Any]], spec: dict[str, Any],
             run_dir: str, threads: int | None = None) -> dict[str, Any]:
    """Run ``func`` on a worker (or in process) and return its result as plain JSON types,
    with the wall time and the provenance of the worker process.

    ``threads``: numba threads for the run to start with (at most the worker's
    NUMBA_NUM_THREADS; the provenance records ``numba_threads``, the count at the start), and
    the solver then follows the :data:`THREADS_FILE` of ``run_dir``; None to leave numba as it
    is. It is not part of the spec: the solver's results do not depend on it, so neither does
    the run's digest.
    Converting to JSON here, not in the caller, makes a result that cannot be stored fail as
    that run's error, naming its digest, instead of breaking the collection loop."""
    used = None
    follow: contextlib.AbstractContextManager[Any] = contextlib.nullcontext()
    if threads is not None:
        import numba

        from soilpen.solver.stepper import follow_thread_source

        numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))
        used = numba.get_num_threads()
        hint = Path(run_dir) / THREADS_FILE
        follow = follow_thread_source(lambda: _read_threads(hint))
    start = time.perf_counter()
    with follow:
        result = func(spec, Path(run_dir))
    elapsed_s = time.perf_counter() - start
    if not isinstance(result, Mapping):
        raise TypeError(f"{getattr(func, '__name__', func)!s} returned "
                        f"{type(result).__name__}, not a dict")
    run_provenance = provenance()
    if used is not None:
        run_provenance["numba_threads"] = used
    return {
        "result": to_jsonable(result, nonfinite="null", where="result"),
        "elapsed_s": elapsed_s,
        "provenance": run_provenance,
    }


def _worker_environment() -> dict[str, str | None]:
    """The worker-thread variables of :data:`WORKER_ENV` as a worker process sees them."""
    return {name: os.environ.get(name) for name in WORKER_ENV}


# --------------------------------------------------------------------------- run_many

class _Book:
    """Bookkeeping of one :func:`run_many` call: stores results, counts, reports progress."""

    def __init__(self, cache: RunCache, total: int, done: int,
                 progress: ProgressCallback | None, label: str) -> None:
        self.cache = cache
        self.total = total
        self.done = done
        self.progress = progress
        self.label = label
        self.failures: list[tuple[str, str, Path, BaseException]] = []

    def report(self, running: int, message: str) -> None:
        if self.progress is not None:
            self.progress(self.done, running, self.total, message)

    def finished(self, spec: dict[str, Any], digest: str, payload: dict[str, Any],
                 running: int) -> dict[str, Any]:
        result = self.cache.store(spec, payload["result"], elapsed_s=payload["elapsed_s"],
                                  run_provenance=payload["provenance"])
        self.done += 1
        logger.info("%s: run %s finished in %.3g s", self.label, digest, payload["elapsed_s"])
        self.report(running, f"run {digest[:12]} finished in {payload['elapsed_s']:.3g} s")
        return result

    def failed(self, digest: str, exc: BaseException, running: int) -> None:
        run_dir = self.cache.root / digest
        message = (f"run {digest} failed (run folder {run_dir}): "
                   f"{type(exc).__name__}: {exc}")
        logger.error("%s: %s", self.label, message)
        self.failures.append((digest, message, run_dir, exc))
        self.report(running, f"run {digest[:12]} FAILED: {type(exc).__name__}: {exc}")

    def raise_failures(self) -> None:
        if not self.failures:
            return
        digest, message, run_dir, exc = self.failures[0]
        summary = [(d, m) for d, m, _, _ in self.failures]
        if len(self.failures) > 1:
            message = (f"{len(self.failures)} runs failed; the first: {message}; others: "
                       + ", ".join(d for d, _ in summary[1:]))
        raise RunError(message, digest=digest, run_dir=run_dir, failures=summary,
                       original=exc) from exc


def _run_in_process(todo: dict[str, dict[str, Any]], func: Callable, cache: RunCache,
                    book: _Book, keep_going: bool) -> dict[str, dict[str, Any]]:
    results: dict[str, dict[str, Any]] = {}
    for i, (digest, spec) in enumerate(todo.items()):
        run_dir = cache.prepare(spec)
        # one run at a time: the next one starts unless this was the last
        running = 1 if i + 1 < len(todo) else 0
        try:
            payload = _execute(func, spec, str(run_dir))
        except RunInterruptedError:  # the user's Ctrl-C: not a failure of the run
            raise
        except Exception as exc:  # any failure of the run is reported as a RunError
            book.failed(digest, exc, running if keep_going else 0)
            if not keep_going:
                break
            continue
        results[digest] = book.finished(spec, digest, payload, running)
    return results


@contextlib.contextmanager
def _local_cluster(n_workers: int) -> Iterator[Any]:
    """A LocalCluster of ``n_workers`` processes, one task thread and
    :func:`local_worker_env` each."""
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                      env=local_worker_env(), dashboard_address=None,
                      silence_logs=logging.ERROR) as cluster:
        yield cluster


@contextlib.contextmanager
def shared_scheduler(address: str | None, n_workers: int = 2) -> Iterator[str | None]:
    """The scheduler address for many :func:`run_many` / :func:`run_adaptive` calls: ``address``
    as given (a cluster's, or ``"synchronous"``), or, for None, one local cluster of
    ``n_workers`` started for the whole ``with`` block instead of one per call (its runs get
    elastic threads, as those of a cluster started for one call)."""
    if address is not None:
        yield address
        return
    with _local_cluster(n_workers) as cluster:
        local = cluster.scheduler_address
        _LOCAL_SCHEDULERS.add(local)
        try:
            yield local
        finally:
            _LOCAL_SCHEDULERS.discard(local)


@contextlib.contextmanager
def _client(scheduler_address: str | None, n_workers: int) -> Iterator[tuple[Any, int | None]]:
    """A Dask client of a local cluster started for one call (address None), of one started by
    :func:`shared_scheduler`, or of the cluster at ``scheduler_address`` (whose workers'
    environment is checked), with the cores its runs share (:func:`_elastic_cores`; None
    for a cluster started elsewhere: one numba thread a worker, as its workers were set up)."""
    from dask.distributed import Client

    if scheduler_address is None:
        with _local_cluster(n_workers) as cluster, Client(cluster) as client:
            yield client, _elastic_cores(local_worker_env())
    elif scheduler_address in _LOCAL_SCHEDULERS:
        with Client(scheduler_address) as client:
            yield client, _elastic_cores(local_worker_env())
    else:
        with Client(scheduler_address) as client:
            _check_cluster_env(client, scheduler_address)
            yield client, None


def _submit(client: Any, func: Callable, spec: dict[str, Any], run_dir: Path, label: str,
            digest: str, threads: int | None = None) -> Any:
    # pure=False: a run may depend on files and must never be merged with another task by
    # dask; the digest in the key shows which run is which on the dashboard.
    return client.submit(_execute, func, spec, str(run_dir), threads, pure=False,
                         key=f"{label}-{digest[:16]}-{os.urandom(4).hex()}")


def _future_error(future: Any) -> BaseException:
    """The exception of a future that did not finish (the run's own, re-raised by dask)."""
    try:
        future.result()
    except Exception as err:
        return err
    return RuntimeError(f"future ended with status {future.status}")


def _collect(client: Any, todo: dict[str, dict[str, Any]], func: Callable, cache: RunCache,
             book: _Book, keep_going: bool, cores: int | None) -> dict[str, dict[str, Any]]:
    """Submit every run to ``client`` and store each result as soon as it is done; with
    elastic ``cores`` (:func:`local_worker_env`) each run gets its share of the cores among
    the runs that start together."""
    from dask.distributed import as_completed

    slots = max(1, sum(client.nthreads().values()))
    threads = _run_threads(cores, min(slots, len(todo)))
    shares = _ThreadShares(cores, cache)
    futures = {}
    for digest, spec in todo.items():
        futures[_submit(client, func, spec, cache.prepare(spec), book.label, digest,
                        threads)] = digest
        shares.started(digest, threads)
    remaining = len(futures)
    book.report(min(slots, remaining), f"{remaining} runs submitted to {slots} worker threads")
    results: dict[str, dict[str, Any]] = {}
    left = dict.fromkeys(todo)  # the runs not handed back yet, in the order submitted
    completed = as_completed(futures)
    try:
        for future in completed:
            digest = futures[future]
            left.pop(digest, None)
            shares.done(digest)
            remaining -= 1
            running = min(slots, remaining)
            # which of the runs left are running is the cluster's business: tell them all
            shares.share(list(left), running)
            if future.status == "finished":
                results[digest] = book.finished(todo[digest], digest, future.result(), running)
                continue
            book.failed(digest, _future_error(future), running)
            if not keep_going:
                break
    finally:
        # Fail fast (or an interrupt): keep what is already computed, cancel the rest. Their
        # folders keep no result.json and are redone by the next call.
        for future, digest in futures.items():
            if digest not in results and future.status == "finished":
                with contextlib.suppress(Exception):
                    results[digest] = book.finished(todo[digest], digest, future.result(), 0)
        pending = [f for f in futures if not f.done()]
        if pending:
            client.cancel(pending)
    return results


def _check_cluster_env(client: Any, address: str) -> None:
    """Warn if workers of a cluster started elsewhere would run numba with many threads."""
    try:
        seen = client.run(_worker_environment)
    except Exception as exc:  # a diagnostic only; never fail the runs because of it
        logger.warning("could not read the environment of the workers at %s: %s", address, exc)
        return
    wrong = {w: env for w, env in seen.items()
             if any(env.get(k) != v for k, v in WORKER_ENV.items())}
    if wrong:
        logger.warning(
            "%d of %d workers at %s do not run with %s (they report %s); start them with these "
            "variables set, or numba kernels may oversubscribe the cores",
            len(wrong), len(seen), address,
            " ".join(f"{k}={v}" for k, v in WORKER_ENV.items()),
            next(iter(wrong.values())))


def _check_execution(func: Any, scheduler_address: str | None, n_workers: int | None) -> bool:
    """Validate the execution arguments; True for the in-process loop."""
    if not callable(func):
        raise ConfigError(f"func: must be callable, got {type(func).__name__}")
    if n_workers is not None and (isinstance(n_workers, bool) or not isinstance(n_workers, int)
                                  or n_workers < 0):
        raise ConfigError(f"n_workers: must be an integer >= 0, got {n_workers!r}")
    if scheduler_address not in (None, SYNCHRONOUS):
        if not isinstance(scheduler_address, str) or not scheduler_address.strip():
            raise ConfigError(f"scheduler_address: must be an address string, "
                              f"got {scheduler_address!r}")
        if n_workers is not None:
            raise ConfigError("n_workers: only for the local cluster; the cluster at "
                              f"{scheduler_address} has its own workers")
    return scheduler_address == SYNCHRONOUS or n_workers == 0


def run_many(specs: Sequence[Mapping[str, Any]],
             func: Callable[[dict[str, Any], Path], Mapping[str, Any]], *,
             cache_dir: str | os.PathLike[str],
             scheduler_address: str | None = None,
             n_workers: int | None = None,
             progress: ProgressCallback | None = None,
             label: str = "runs",
             keep_going: bool = False) -> list[dict[str, Any]]:
    """Run ``func`` once per distinct spec, through Dask, with a cache of finished runs.

    Runs already finished in ``cache_dir`` are read from it and ``func`` is not called for
    them, so an interrupted identification resumes where it stopped. Specs with equal digests
    run once. Each result is written to the cache as soon as its run completes, so an
    interruption loses only the runs in flight.

    Parameters
    ----------
    specs : sequence of mapping
        Run descriptions, JSON-able (finite numbers, str keys). The identity of a run is
        :func:`soilpen.io.results.input_digest` of its spec; note that ``300`` and ``300.0``
        differ.
    func : callable ``func(spec: dict, run_dir: Path) -> dict``
        One run. It receives the spec as plain JSON types (as stored in ``spec.json``) and an
        empty folder of its own to write files into; it returns a dict of JSON-able numbers
        whose keys carry their units. On a cluster it must be picklable, best a module-level
        function of a module the workers can import.
    cache_dir : path-like
        Cache folder (layout in ``docs/runner.md``); on a remote cluster, a shared file system
        path the workers see identically.
    scheduler_address : str, optional
        ``None`` (default): start a ``LocalCluster`` of worker processes for this call and
        close it afterwards. An address (``"tcp://host:8786"``): connect a ``Client`` to that
        running cluster (its workers should run with :data:`WORKER_ENV`; a warning is logged
        otherwise). ``"synchronous"``: call ``func`` in this process, in a loop.
    n_workers : int, optional
        Workers of the local cluster, >= 0; default ``min(2, runs to do)``. ``0`` selects the
        in-process loop. Not allowed together with a scheduler address.
    progress : callable, optional
        ``progress(done, running, total, message)`` called once at the start (``done`` = runs
        found in the cache) and whenever a run finishes or fails. ``total`` counts distinct
        specs. See :func:`rich_run_progress`.
    label : str
        Name of this batch in log messages, progress and dask task keys.
    keep_going : bool
        ``False`` (default): stop at the first failed run, cancel the runs not yet finished
        (runs already finished are still cached) and raise. ``True``: let every run finish,
        cache all successes, then raise one error listing every failure.

    Returns
    -------
    list of dict
        The result of each spec, in the order of ``specs`` (duplicates get equal dicts), as
        stored in the cache (JSON types: NaN and inf became ``None``).

    Raises
    ------
    ConfigError
        A spec is not JSON-able, ``n_workers`` is negative or conflicts with the address.
    RunError
        (a :class:`~soilpen.errors.SimulationError`) A run raised; the message names the
        digest, the run folder and the original error, chained as ``__cause__``.
    """
    synchronous = _check_execution(func, scheduler_address, n_workers)

    cache = RunCache(cache_dir)
    plain = [_plain_spec(spec, f"specs[{i}]") for i, spec in enumerate(specs)]
    digests = [input_digest(spec) for spec in plain]
    unique: dict[str, dict[str, Any]] = dict(zip(digests, plain, strict=True))
    results: dict[str, dict[str, Any]] = {}
    todo: dict[str, dict[str, Any]] = {}
    for digest, spec in unique.items():
        cached = cache.get(spec)
        if cached is None:
            todo[digest] = spec
        else:
            results[digest] = cached
    book = _Book(cache, len(unique), len(results), progress, label)
    logger.info("%s: %d distinct runs, %d from the cache %s, %d to run", label, len(unique),
                len(results), cache.root, len(todo))
    if todo:
        if synchronous:
            book.report(1, f"{len(results)} of {len(unique)} from the cache; "
                           f"{len(todo)} to run in process")
            results.update(_run_in_process(todo, func, cache, book, keep_going))
        else:
            book.report(0, f"{len(results)} of {len(unique)} from the cache; "
                           f"{len(todo)} to run")
            workers = min(2, len(todo)) if n_workers is None else n_workers
            with _client(scheduler_address, workers) as (client, cores):
                results.update(_collect(client, todo, func, cache, book, keep_going, cores))
    else:
        book.report(0, f"all {len(unique)} runs from the cache")
    book.raise_failures()
    return [results[d] for d in digests]


# --------------------------------------------------------------------------- run_adaptive

#: ``on_result(tag, result) -> jobs``: the follow-up runs a finished run asks for.
ResultHandler = Callable[[Any, dict[str, Any]], Sequence[tuple[Any, Mapping[str, Any]]]]


def run_adaptive(jobs: Sequence[tuple[Any, Mapping[str, Any]]], on_result: ResultHandler,
                 func: Callable[[dict[str, Any], Path], Mapping[str, Any]], *,
                 cache_dir: str | os.PathLike[str],
                 scheduler_address: str | None = None,
                 n_workers: int | None = None,
                 progress: ProgressCallback | None = None,
                 label: str = "runs",
                 priority: Callable[[Any], float] | None = None) -> int:
    """Run jobs whose follow-ups depend on their results, each started as soon as it is known.

    :func:`run_many` runs a fixed batch. Here each finished run is handed to ``on_result``,
    which returns the next runs it calls for (none, one or several); those start at once, on
    whichever worker is free. Independent sequential searches (the mean and the two ends of a
    confidence interval in the identification) then keep every worker busy instead of waiting
    for the slowest search of each step. Same cache and resume rule as :func:`run_many`: a
    finished run is read from the cache and handed over without running; two jobs with one
    digest run once.

    Parameters
    ----------
    jobs : sequence of (tag, spec)
        The first runs. ``tag`` is any object naming the job for ``on_result``.
    on_result : callable ``on_result(tag, result) -> sequence of (tag, spec)``
        Called in this process, in the order runs finish (cached ones first), with the result
        as stored in the cache (JSON types). An exception in it stops everything and is raised.
    func, cache_dir, scheduler_address, n_workers, progress, label
        As for :func:`run_many` (``progress`` counts the runs known so far as ``total``).
    priority : callable ``priority(tag) -> float``, optional
        Order of the runs waiting for a worker: the smallest first (then in the order they
        became known). No more runs are handed to the cluster than it has threads, so a run
        that becomes known later but matters more (the next run of a sequence that everything
        else waits for) is not queued behind runs submitted before it. None: in order.

    Returns
    -------
    int
        Number of distinct runs handed over (cached ones included).

    Raises
    ------
    ConfigError
        A spec is not JSON-able; bad ``n_workers`` or address.
    RunError
        A run raised; the runs in flight are cancelled (finished ones stay cached).
    """
    synchronous = _check_execution(func, scheduler_address, n_workers)
    cache = RunCache(cache_dir)
    book = _Book(cache, 0, 0, progress, label)
    ready: collections.deque[tuple[Any, dict[str, Any]]] = collections.deque()
    waiting: dict[str, list[Any]] = {}  # digest of a run to start or in flight -> its tags
    to_start: list[tuple[float, int, str, dict[str, Any]]] = []  # a heap: priority, order
    known = itertools.count()

    def add(new_jobs: Sequence[tuple[Any, Mapping[str, Any]]]) -> None:
        for tag, spec in new_jobs:
            plain = _plain_spec(spec, f"{label}: the spec of job {tag!r}")
            digest = input_digest(plain)
            if digest in waiting:
                waiting[digest].append(tag)
                continue
            book.total += 1
            cached = cache.get(plain)
            if cached is not None:
                book.done += 1
                ready.append((tag, cached))
                continue
            waiting[digest] = [tag]
            rank = 0.0 if priority is None else float(priority(tag))
            heapq.heappush(to_start, (rank, next(known), digest, plain))

    def hand_over() -> None:
        while ready:
            tag, result = ready.popleft()
            add(on_result(tag, result))

    def release(digest: str, result: dict[str, Any]) -> None:
        for tag in waiting.pop(digest):
            ready.append((tag, result))

    add(jobs)
    hand_over()
    if not to_start:
        book.report(0, f"all {book.total} runs from the cache")
        return book.total
    if synchronous:
        while to_start:
            _, _, digest, spec = heapq.heappop(to_start)
            run_dir = cache.prepare(spec)
            try:
                payload = _execute(func, spec, str(run_dir))
            except RunInterruptedError:  # the user's Ctrl-C: not a failure of the run
                raise
            except Exception as exc:  # any failure of the run is reported as a RunError
                book.failed(digest, exc, 0)
                book.raise_failures()
            release(digest, book.finished(spec, digest, payload, 1 if to_start else 0))
            hand_over()
        return book.total

    from dask.distributed import as_completed

    def drive(client: Any, cores: int | None) -> None:
        futures: dict[Any, tuple[str, dict[str, Any]]] = {}
        completed = as_completed()
        shares = _ThreadShares(cores, cache)

        def slots() -> int:  # read at each hand-over: a cluster's workers may come and go
            return max(1, sum(client.nthreads().values()))

        def submit() -> None:
            free = slots() - len(futures)
            # the runs that start now share the cores with those in flight (elastic threads:
            # a run alone, while a search waits for it, takes every core), and those in flight
            # are told their new share
            threads = _run_threads(cores, len(futures) + min(free, len(to_start)))
            shares.share([d for d, _ in futures.values()],
                         len(futures) + min(free, len(to_start)))
            while to_start and free > 0:
                free -= 1
                _, _, digest, spec = heapq.heappop(to_start)
                future = _submit(client, func, spec, cache.prepare(spec), label, digest,
                                 threads)
                shares.started(digest, threads)
                futures[future] = (digest, spec)
                completed.add(future)

        submit()
        try:
            for future in completed:
                digest, spec = futures.pop(future)
                shares.done(digest)
                running = len(futures)  # never more than the threads at the last hand-over
                if future.status != "finished":
                    book.failed(digest, _future_error(future), 0)
                    book.raise_failures()
                release(digest, book.finished(spec, digest, future.result(), running))
                hand_over()
                submit()
        finally:
            # a failure, an error in on_result or an interrupt: cancel what is still running
            # (its folder keeps no result.json and is redone by the next call)
            pending = [f for f in futures if not f.done()]
            if pending:
                client.cancel(pending)

    book.report(0, f"{book.done} of {book.total} from the cache; {len(to_start)} to run")
    with _client(scheduler_address, 2 if n_workers is None else n_workers) as (client, cores):
        drive(client, cores)
    return book.total


# --------------------------------------------------------------------------- progress display

class _Eta:
    """Remaining time from the rate of runs finished since the first report.

    Runs found in the cache come in with the first report and finish in no time; counting
    them would make the first estimate far too optimistic, so they are the baseline."""

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        self.clock = clock
        self.start: float | None = None
        self.baseline = 0

    def __call__(self, done: int, total: int) -> float:
        """Seconds left (NaN while no run has finished since the start)."""
        now = self.clock()
        if self.start is None:
            self.start, self.baseline = now, done
        executed = done - self.baseline
        if done >= total:
            return 0.0
        if executed <= 0:
            return math.nan
        return (total - done) * (now - self.start) / executed


def _format_seconds(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    seconds = round(seconds)
    hours, rest = divmod(seconds, 3600)
    minutes, secs = divmod(rest, 60)
    return f"{hours}:{minutes:02d}:{secs:02d}" if hours else f"{minutes}:{secs:02d}"


@contextlib.contextmanager
def rich_run_progress(label: str = "runs", *, console: Any = None) -> Iterator[ProgressCallback]:
    """Show the progress of :func:`run_many` as a rich bar: runs done / total, running, ETA.

    Parameters
    ----------
    label : str
        Text before the bar.
    console : rich.console.Console, optional
        Where to draw; default a console on stderr (stdout stays free for results).

    Yields
    ------
    callable
        ``progress(done, running, total, message)`` to pass to :func:`run_many`.

    Examples
    --------
    >>> with rich_run_progress("yield curve") as progress:          # doctest: +SKIP
    ...     results = run_many(specs, simulate, cache_dir="cache", progress=progress)
    """
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

    out = console if console is not None else Console(stderr=True)
    eta = _Eta()
    columns = (
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("runs, {task.fields[running]} running, ETA {task.fields[eta]}"),
        TextColumn("{task.fields[message]}", style="dim"),
    )
    # no live bar off a terminal (a log file): plain lines as runs finish, at most every minute
    lines = None if out.is_terminal else ProgressLines(out, label, step=0.0)
    with Progress(*columns, console=out, transient=False) as bar:
        task = bar.add_task(label, total=None, running=0, eta="?", message="")

        def update(done: int, running: int, total: int, message: str) -> None:
            bar.update(task, completed=done, total=total, running=running,
                       eta=_format_seconds(eta(done, total)), message=message)
            if lines is not None and total:
                lines(done / total, f"{done}/{total} runs, {running} running, ETA "
                                    f"{_format_seconds(eta(done, total))}"
                                    + (f", {message}" if message else ""))

        yield update
