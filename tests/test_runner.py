"""Tests of soilpen.identify.runner: digest cache, resume, duplicates, order, Dask execution.

The run functions are tiny: they sleep a little and return numbers derived from the spec, and
each call leaves one file in a log folder named in the spec, so that the number of calls is
counted independently of the cache under test (the cache may clear run folders; the log
folder it never touches).
"""

from __future__ import annotations

import io
import json
import logging
import math
import os
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

from soilpen.errors import (
    ConfigError,
    DataError,
    MeshFailureError,
    RunInterruptedError,
    SimulationError,
)
from soilpen.identify import WORKER_ENV, RunCache, RunError, rich_run_progress, run_many, runner
from soilpen.identify.runner import (
    RESULT_FILE,
    SPEC_FILE,
    _Eta,
    _run_threads,
    local_worker_env,
    run_adaptive,
)
from soilpen.io.results import input_digest

# --------------------------------------------------------------------------- run functions
# Module level, so that dask workers can unpickle them by reference (this module is importable
# in the workers: multiprocessing's spawn passes sys.path on, pytest put tests/ on it).


def _log_call(spec: dict, run_dir: Path) -> None:
    """One file per call in the spec's log folder (race-free with several workers), plus a
    line in the run folder."""
    log = Path(spec["log_dir"])
    (log / f"{uuid.uuid4().hex}.call").write_text(json.dumps(spec["name"]), encoding="utf-8")
    with open(run_dir / "calls.txt", "a", encoding="utf-8") as fh:
        fh.write(f"{spec['name']}\n")


def expected_force_N(spec: dict) -> float:
    """What the fake run returns: a Poncelet-like force alpha V^2 + gamma."""
    return 0.5 * spec["velocity_m_s"] ** 2 + 10.0


def fake_run(spec: dict, run_dir: Path) -> dict:
    _log_call(spec, run_dir)
    time.sleep(spec.get("sleep_s", 0.05))
    return {"force_N": expected_force_N(spec), "velocity_m_s": spec["velocity_m_s"],
            "plateau_force_N": math.nan, "nodes_Pa": (1.0, 2.0)}


def fail_on_third(spec: dict, run_dir: Path) -> dict:
    """Works like fake_run except for the spec with index 2 (the third)."""
    if spec["index"] == 2:
        _log_call(spec, run_dir)
        (run_dir / "partial.txt").write_text("half a run", encoding="utf-8")
        raise ValueError(f"solver blew up at V = {spec['velocity_m_s']} m/s")
    return fake_run(spec, run_dir)


def fail_if_flagged(spec: dict, run_dir: Path) -> dict:
    if spec.get("fail"):
        _log_call(spec, run_dir)
        raise ValueError(f"boom {spec['name']}")
    return fake_run(spec, run_dir)


def env_run(spec: dict, run_dir: Path) -> dict:
    """Reports what the worker process sees: environment, numba's thread count, pid."""
    import numba

    out = fake_run(spec, run_dir)
    out.update({f"env_{k}": os.environ.get(k) for k in WORKER_ENV})
    out["numba_config_threads"] = numba.config.NUMBA_NUM_THREADS
    out["numba_threads"] = numba.get_num_threads()
    out["pid"] = os.getpid()
    return out


def waits_for_more_threads(spec: dict, run_dir: Path) -> dict:
    """Reads its run folder's threads file (elastic threads) until it says more than the
    count the run started with, or ``sleep_s`` has passed; reports what it saw."""
    import numba

    from soilpen.identify.runner import THREADS_FILE

    start = numba.get_num_threads()
    seen = None
    deadline = time.monotonic() + spec.get("sleep_s", 0.05)
    while time.monotonic() < deadline:
        path = run_dir / THREADS_FILE
        seen = int(path.read_text()) if path.exists() else None
        if seen is not None and seen > start:
            break
        time.sleep(0.02)
    out = fake_run({**spec, "sleep_s": 0.0}, run_dir)
    out.update(started_threads=start, file_threads=seen)
    return out


def mesh_failure(spec: dict, run_dir: Path) -> dict:
    raise MeshFailureError("cell inverted", cycle=17, time_s=2.5e-4, cell=(3, 4))


def not_a_dict(spec: dict, run_dir: Path) -> list:
    return [1.0, 2.0]


# --------------------------------------------------------------------------- helpers

def make_specs(log_dir: Path, velocities, **extra) -> list[dict]:
    log_dir.mkdir(exist_ok=True)
    return [{"scenario": "reversed", "name": f"v{v:g}", "index": i, "velocity_m_s": float(v),
             "log_dir": str(log_dir), **extra} for i, v in enumerate(velocities)]


def calls(log_dir: Path) -> list[str]:
    return sorted(json.loads(p.read_text(encoding="utf-8")) for p in log_dir.glob("*.call"))


def check_results(results: list[dict], specs: list[dict]) -> None:
    assert len(results) == len(specs)
    for res, spec in zip(results, specs, strict=True):
        assert res["force_N"] == expected_force_N(spec)
        assert res["velocity_m_s"] == spec["velocity_m_s"]


# --------------------------------------------------------------------------- cache

def test_cache_hit_skips_the_call(tmp_path):
    log, cache_dir = tmp_path / "log", tmp_path / "cache"
    specs = make_specs(log, [50, 100, 200])
    first = run_many(specs, fake_run, cache_dir=cache_dir, n_workers=0)
    check_results(first, specs)
    assert calls(log) == ["v100", "v200", "v50"]
    # NaN cannot be JSON: it comes back as None, from a fresh run and from the cache alike
    assert first[0]["plateau_force_N"] is None
    assert first[0]["nodes_Pa"] == [1.0, 2.0]

    second = run_many(specs, fake_run, cache_dir=cache_dir, scheduler_address="synchronous")
    assert second == first
    assert len(calls(log)) == 3  # no new call
    cache = RunCache(cache_dir)
    for spec, res in zip(specs, first, strict=True):
        folder = cache_dir / input_digest(spec)
        assert cache.run_dir(spec) == folder.resolve()
        assert (folder / "calls.txt").read_text(encoding="utf-8") == f"{spec['name']}\n"
        assert json.loads((folder / SPEC_FILE).read_text(encoding="utf-8")) == spec
        assert cache.get(spec) == res
        record = cache.record(spec)
        assert record["digest"] == input_digest(spec)
        assert record["elapsed_s"] >= 0.05
        assert record["provenance"]["soilpen_version"]


def test_get_unknown_spec_is_none_and_cache_root_is_created(tmp_path):
    cache = RunCache(tmp_path / "a" / "b")
    assert cache.root.is_dir()
    assert cache.get({"velocity_m_s": 1.0}) is None
    assert not cache.is_finished({"velocity_m_s": 1.0})


def test_duplicates_run_once_and_order_is_preserved(tmp_path):
    log = tmp_path / "log"
    a, b, c = make_specs(log, [300, 50, 120])
    specs = [a, b, a, c, b, dict(reversed(list(a.items())))]  # key order does not matter
    seen = []
    results = run_many(specs, fake_run, cache_dir=tmp_path / "cache", n_workers=0,
                       progress=lambda *args: seen.append(args))
    check_results(results, specs)
    assert calls(log) == ["v120", "v300", "v50"]
    assert results[0] == results[2] == results[5]
    assert seen[-1][0] == seen[-1][2] == 3  # done == total == distinct specs


def test_resume_after_interruption_runs_only_unfinished(tmp_path):
    log, cache_dir = tmp_path / "log", tmp_path / "cache"
    specs = make_specs(log, [50, 100, 200, 300, 450])
    with pytest.raises(SimulationError) as info:
        run_many(specs, fail_on_third, cache_dir=cache_dir, n_workers=0)
    err = info.value
    digest = input_digest(specs[2])
    assert isinstance(err, RunError)
    assert digest in str(err)
    assert str(cache_dir.resolve() / digest) in str(err)
    assert "ValueError: solver blew up at V = 200.0 m/s" in str(err)
    assert isinstance(err.__cause__, ValueError)
    assert err.digest == digest and err.run_dir == cache_dir.resolve() / digest
    # fail fast in process: the 4th and 5th never started; the first two are cached
    assert calls(log) == ["v100", "v200", "v50"]
    cache = RunCache(cache_dir)
    assert [cache.is_finished(s) for s in specs] == [True, True, False, False, False]
    assert (cache_dir / digest / "partial.txt").exists()

    results = run_many(specs, fake_run, cache_dir=cache_dir, n_workers=0)
    check_results(results, specs)
    # one more call for each unfinished spec: the failed third and the two never started
    assert calls(log) == sorted(["v50", "v100", "v200", "v200", "v300", "v450"])
    assert not (cache_dir / digest / "partial.txt").exists()  # the failed attempt was cleared


def interrupted_on_third(spec: dict, run_dir: Path) -> dict:
    """Works like fake_run except that the user interrupts the third run."""
    if spec["index"] == 2:
        raise RunInterruptedError("interrupted by the user at t = 1e-05 s, cycle 9")
    return fake_run(spec, run_dir)


@pytest.mark.parametrize("keep_going", [False, True])
def test_ctrl_c_in_process_stops_the_series_as_an_interruption(tmp_path, keep_going):
    """A run stopped by the user is not a failed run: in process the interruption passes
    through run_many as it is (the CLI then exits 130), even with keep_going, and the runs
    finished before it are cached."""
    log, cache_dir = tmp_path / "log", tmp_path / "cache"
    specs = make_specs(log, [50, 100, 200, 300, 450])
    with pytest.raises(RunInterruptedError, match="interrupted by the user"):
        run_many(specs, interrupted_on_third, cache_dir=cache_dir, n_workers=0,
                 keep_going=keep_going)
    cache = RunCache(cache_dir)
    assert [cache.is_finished(s) for s in specs] == [True, True, False, False, False]


def test_keep_going_runs_everything_and_lists_failures(tmp_path):
    log, cache_dir = tmp_path / "log", tmp_path / "cache"
    specs = make_specs(log, [50, 100, 200, 300])
    specs[1]["fail"] = True
    specs[3]["fail"] = True
    with pytest.raises(RunError) as info:
        run_many(specs, fail_if_flagged, cache_dir=cache_dir, n_workers=0, keep_going=True)
    assert [d for d, _ in info.value.failures] == [input_digest(specs[1]),
                                                    input_digest(specs[3])]
    assert "2 runs failed" in str(info.value)
    cache = RunCache(cache_dir)
    assert [cache.is_finished(s) for s in specs] == [True, False, True, False]


def test_half_written_run_folder_is_redone(tmp_path):
    log, cache_dir = tmp_path / "log", tmp_path / "cache"
    (spec,) = make_specs(log, [80])
    folder = cache_dir / input_digest(spec)
    folder.mkdir(parents=True)
    (folder / SPEC_FILE).write_text("{}", encoding="utf-8")
    (folder / "history.nc").write_text("truncated", encoding="utf-8")
    (result,) = run_many([spec], fake_run, cache_dir=cache_dir, n_workers=0)
    assert result["force_N"] == expected_force_N(spec)
    assert calls(log) == ["v80"]
    assert not (folder / "history.nc").exists()
    assert json.loads((folder / SPEC_FILE).read_text(encoding="utf-8")) == spec
    assert (folder / RESULT_FILE).is_file()


def test_corrupt_result_file_is_a_data_error(tmp_path):
    (spec,) = make_specs(tmp_path / "log", [80])
    cache = RunCache(tmp_path / "cache")
    run_many([spec], fake_run, cache_dir=cache.root, n_workers=0)
    path = cache.run_dir(spec) / RESULT_FILE
    path.write_text('{"digest": "', encoding="utf-8")
    with pytest.raises(DataError, match=RESULT_FILE):
        cache.get(spec)
    path.write_text(json.dumps({"digest": "0" * 64, "result": {}}), encoding="utf-8")
    with pytest.raises(DataError, match="digest"):
        cache.get(spec)


# --------------------------------------------------------------------------- errors

def test_bad_specs_and_options_are_config_errors(tmp_path):
    good = {"velocity_m_s": 1.0}
    with pytest.raises(ConfigError, match=r"specs\[1\]"):
        run_many([good, {"velocity_m_s": math.nan}], fake_run, cache_dir=tmp_path, n_workers=0)
    with pytest.raises(ConfigError, match=r"specs\[0\]"):
        run_many([{"velocity_m_s": object()}], fake_run, cache_dir=tmp_path, n_workers=0)
    with pytest.raises(ConfigError, match=r"specs\[0\]"):
        run_many([[1, 2]], fake_run, cache_dir=tmp_path, n_workers=0)
    with pytest.raises(ConfigError, match="n_workers"):
        run_many([good], fake_run, cache_dir=tmp_path, n_workers=-1)
    with pytest.raises(ConfigError, match="n_workers"):
        run_many([good], fake_run, cache_dir=tmp_path, n_workers=2,
                 scheduler_address="tcp://127.0.0.1:1")
    with pytest.raises(ConfigError, match="func"):
        run_many([good], "fake_run", cache_dir=tmp_path, n_workers=0)
    (tmp_path / "file").write_text("x", encoding="utf-8")
    with pytest.raises(ConfigError, match="cache_dir"):
        RunCache(tmp_path / "file")
    assert run_many([], fake_run, cache_dir=tmp_path / "empty") == []


def test_run_error_keeps_the_simulation_details(tmp_path):
    with pytest.raises(RunError) as info:
        run_many([{"velocity_m_s": 5.0}], mesh_failure, cache_dir=tmp_path, n_workers=0)
    err = info.value
    assert (err.cycle, err.time_s, err.cell) == (17, 2.5e-4, (3, 4))
    assert "MeshFailureError: cell inverted" in str(err)
    assert isinstance(err.__cause__, MeshFailureError)


def test_a_result_that_is_not_a_dict_fails_that_run(tmp_path):
    spec = {"velocity_m_s": 5.0}
    with pytest.raises(RunError, match="not a dict"):
        run_many([spec], not_a_dict, cache_dir=tmp_path, n_workers=0)
    assert not RunCache(tmp_path).is_finished(spec)


def test_importing_the_runner_imports_neither_dask_nor_rich():
    code = ("import sys, soilpen.identify.runner; "
            "print(sorted(m for m in ('dask', 'distributed', 'rich') if m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True, timeout=60)
    assert done.stdout.strip() == "[]"


# --------------------------------------------------------------------------- progress

def test_progress_counts_cached_and_new_runs(tmp_path):
    log, cache_dir = tmp_path / "log", tmp_path / "cache"
    specs = make_specs(log, [50, 100, 200, 300])
    run_many(specs[:2], fake_run, cache_dir=cache_dir, n_workers=0)
    seen = []
    run_many(specs, fake_run, cache_dir=cache_dir, n_workers=0,
             progress=lambda *args: seen.append(args))
    assert seen[0][0] == 2 and seen[0][2] == 4  # the cached ones come first
    assert [s[0] for s in seen[1:]] == [3, 4]
    assert [s[1] for s in seen[1:]] == [1, 0]  # in process: one in flight, then none
    assert all(isinstance(s[3], str) and s[3] for s in seen)


def test_eta_ignores_cached_runs():
    now = [100.0]
    eta = _Eta(clock=lambda: now[0])
    assert math.isnan(eta(2, 10))  # 2 from the cache, nothing measured yet
    now[0] = 104.0
    # 2 runs executed in 4 s -> 2 s per run, 6 left
    assert eta(4, 10) == pytest.approx(12.0)
    now[0] = 120.0
    assert eta(10, 10) == 0.0


def test_rich_progress_writes_done_over_total(tmp_path):
    from rich.console import Console

    buffer = io.StringIO()
    console = Console(file=buffer, force_terminal=False, width=200)
    specs = make_specs(tmp_path / "log", [50, 100, 200])
    with rich_run_progress("yield curve", console=console) as progress:
        run_many(specs, fake_run, cache_dir=tmp_path / "cache", n_workers=0, progress=progress)
    text = buffer.getvalue()
    assert "yield curve" in text
    assert "3/3" in text
    assert "0 running" in text


# --------------------------------------------------------------------------- dask

def test_local_cluster_gives_a_lone_run_every_core(tmp_path):
    log, cache_dir = tmp_path / "log", tmp_path / "cache"
    specs = make_specs(log, [450, 50, 300, 100], sleep_s=0.2)
    specs[2]["fail"] = True
    seen = []
    # keep_going: the other three must all be cached even though one failed
    with pytest.raises(RunError, match=input_digest(specs[2])):
        run_many(specs, fail_if_flagged, cache_dir=cache_dir, n_workers=2, keep_going=True,
                 progress=lambda *args: seen.append(args))
    assert calls(log) == ["v100", "v300", "v450", "v50"]
    assert seen[-1][:3] == (3, 0, 4)
    cache = RunCache(cache_dir)
    assert [cache.is_finished(s) for s in specs] == [True, True, False, True]

    del specs[2]["fail"]
    env_before = os.environ.get("NUMBA_NUM_THREADS")
    t0 = time.perf_counter()
    # default scheduler: a LocalCluster of min(2, 1) = 1 worker for the one unfinished run
    results = run_many(specs, env_run, cache_dir=cache_dir)
    assert time.perf_counter() - t0 < 60.0
    check_results(results, specs)
    assert len(calls(log)) == 5
    fresh = results[2]
    assert fresh["pid"] != os.getpid()  # ran in a worker process
    env = local_worker_env()
    cores = int(env["NUMBA_NUM_THREADS"])
    assert fresh["numba_config_threads"] == cores
    # the one run in flight is given every core the workers may use (elastic threads)
    assert fresh["numba_threads"] == cores
    assert RunCache(cache_dir).record(specs[2])["provenance"]["numba_threads"] == cores
    assert {k: fresh[f"env_{k}"] for k in WORKER_ENV} == {k: env.get(k) for k in WORKER_ENV}
    if cores > 1:
        assert env["NUMBA_THREADING_LAYER"] == "omp" and env["OMP_WAIT_POLICY"] == "PASSIVE"
    # the workers' environment is given to the Nanny, it does not leak into this process
    assert os.environ.get("NUMBA_NUM_THREADS") == env_before


def test_existing_cluster_by_address(tmp_path, caplog):
    from dask.distributed import LocalCluster

    log, cache_dir = tmp_path / "log", tmp_path / "cache"
    specs = make_specs(log, [50, 100, 200, 300, 450, 600], sleep_s=0.3)
    specs[1]["fail"] = True
    # someone else's cluster, whose workers were not started with one numba thread
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None, env={"NUMBA_NUM_THREADS": "2"},
                      silence_logs=logging.ERROR) as cluster:
        address = cluster.scheduler_address
        with caplog.at_level(logging.WARNING, logger="soilpen.identify.runner"), \
                pytest.raises(RunError, match="boom v100"):
            run_many(specs, fail_if_flagged, cache_dir=cache_dir, scheduler_address=address)
        assert "NUMBA_NUM_THREADS=1" in caplog.text
        cache = RunCache(cache_dir)
        finished = [cache.is_finished(s) for s in specs]
        assert not finished[1]
        # fail fast: the error came after about one run per worker, so runs were cancelled
        assert sum(finished) < len(specs) - 1
        # a cancelled run that had already started still finishes its sleep on the worker;
        # let it, so that its call is counted before the resume, not during it
        time.sleep(0.6)
        n_before = len(calls(log))

        del specs[1]["fail"]
        results = run_many(specs, env_run, cache_dir=cache_dir, scheduler_address=address)
        check_results(results, specs)
        # only the unfinished runs were redone
        assert len(calls(log)) == n_before + (len(specs) - sum(finished))
        fresh = results[1]
        assert fresh["pid"] != os.getpid()
        assert fresh["env_NUMBA_NUM_THREADS"] == "2"
        assert fresh["numba_config_threads"] == 2


# --------------------------------------------------------------------------- run_adaptive

def chains(log: Path, lengths: dict[str, int], sleep_s: dict[str, float]):
    """Independent chains of runs: chain c's run k+1 is asked for by its run k's result."""
    log.mkdir(exist_ok=True)
    order: list[tuple[str, int]] = []

    def spec(c: str, k: int) -> dict:
        return {"scenario": "chain", "name": f"{c}{k}", "velocity_m_s": 10.0 * (k + 1),
                "log_dir": str(log), "sleep_s": sleep_s[c], "chain": c}

    def on_result(tag, result):
        c, k = tag
        assert result["force_N"] == expected_force_N(spec(c, k))
        order.append(tag)
        return [((c, k + 1), spec(c, k + 1))] if k + 1 < lengths[c] else []

    return [((c, 0), spec(c, 0)) for c in lengths], on_result, order


def test_adaptive_runs_follow_ups_reads_the_cache_and_merges_duplicates(tmp_path):
    log, cache_dir = tmp_path / "log", tmp_path / "cache"
    jobs, on_result, order = chains(log, {"a": 3, "b": 2}, {"a": 0.0, "b": 0.0})
    seen = []
    n = run_adaptive(jobs, on_result, fake_run, cache_dir=cache_dir,
                     scheduler_address="synchronous", progress=lambda *a: seen.append(a))
    assert n == 5
    assert sorted(order) == [("a", 0), ("a", 1), ("a", 2), ("b", 0), ("b", 1)]
    assert calls(log) == ["a0", "a1", "a2", "b0", "b1"]
    assert seen[-1][:3] == (5, 0, 5)
    # a rerun reads everything from the cache and still walks the chains
    jobs, on_result, order = chains(log, {"a": 3, "b": 2}, {"a": 0.0, "b": 0.0})
    assert run_adaptive(jobs, on_result, fake_run, cache_dir=cache_dir, n_workers=0) == 5
    assert len(order) == 5 and len(calls(log)) == 5
    # two jobs with one spec: one run, both tags get the result
    spec = make_specs(log, [77])[0]
    got = []
    run_adaptive([("x", spec), ("y", spec)], lambda t, r: got.append((t, r["force_N"])) or [],
                 fake_run, cache_dir=cache_dir, n_workers=0)
    assert got == [("x", expected_force_N(spec)), ("y", expected_force_N(spec))]
    assert calls(log).count("v77") == 1


def test_adaptive_runs_waiting_for_a_worker_start_by_priority(tmp_path):
    """The runs waiting for a worker start smallest priority first, the others in the order
    they became known: chain b's follow-up starts before chain a's first run."""
    log, cache_dir = tmp_path / "log", tmp_path / "cache"
    jobs, on_result, order = chains(log, {"a": 3, "b": 2}, {"a": 0.0, "b": 0.0})
    run_adaptive(jobs, on_result, fake_run, cache_dir=cache_dir, n_workers=0,
                 priority=lambda tag: {"a": 1.0, "b": 0.0}[tag[0]])
    assert order == [("b", 0), ("b", 1), ("a", 0), ("a", 1), ("a", 2)]
    # on a cluster of two workers the chain that matters most never waits behind the others:
    # three chains of equal runs, chain p first, and at most two runs handed over at a time
    log, cache_dir = tmp_path / "log2", tmp_path / "cache2"
    jobs, on_result, order = chains(log, {"q": 2, "r": 2, "p": 3},
                                    {"p": 0.4, "q": 0.4, "r": 0.4})
    run_adaptive(jobs, on_result, fake_run, cache_dir=cache_dir, n_workers=2,
                 priority=lambda tag: {"p": 0.0, "q": 1.0, "r": 2.0}[tag[0]])
    p_done = [k for k, tag in enumerate(order) if tag[0] == "p"]
    r_first = next(k for k, tag in enumerate(order) if tag[0] == "r")
    assert p_done[-1] < len(order) - 1 and r_first > p_done[0], order


def test_adaptive_failure_is_a_run_error_and_keeps_finished_runs(tmp_path):
    log, cache_dir = tmp_path / "log", tmp_path / "cache"
    specs = make_specs(log, [50, 100, 200])
    specs[1]["fail"] = True

    def follow(tag, result):
        return [(tag + 1, specs[tag + 1])] if tag + 1 < len(specs) else []

    with pytest.raises(RunError, match="boom v100"):
        run_adaptive([(0, specs[0])], follow, fail_if_flagged, cache_dir=cache_dir,
                     n_workers=0)
    cache = RunCache(cache_dir)
    assert [cache.is_finished(s) for s in specs] == [True, False, False]
    with pytest.raises(ConfigError, match="job 'bad'"):
        run_adaptive([("bad", {"v": math.nan})], follow, fake_run, cache_dir=cache_dir,
                     n_workers=0)


def test_adaptive_chains_do_not_wait_for_each_other_on_a_cluster(tmp_path):
    """On two workers a chain of short runs is done while a long run of another chain is
    still running: each follow-up starts as soon as it is known (no lock step)."""
    log, cache_dir = tmp_path / "log", tmp_path / "cache"
    jobs, on_result, order = chains(log, {"fast": 4, "slow": 2}, {"fast": 0.05, "slow": 3.0})
    run_adaptive(jobs, on_result, fake_run, cache_dir=cache_dir, n_workers=2)
    assert order[:4] == [("fast", 0), ("fast", 1), ("fast", 2), ("fast", 3)]
    assert order[4:] == [("slow", 0), ("slow", 1)]
    # the same results as in process
    jobs, on_result, again = chains(log, {"fast": 4, "slow": 2}, {"fast": 0.05, "slow": 3.0})
    run_adaptive(jobs, on_result, fake_run, cache_dir=cache_dir, n_workers=0)
    assert sorted(again) == sorted(order)


def test_threads_of_a_run_are_its_share_of_the_cores(monkeypatch):
    assert _run_threads(None, 1) is None  # a cluster started elsewhere: numba as it is
    assert [_run_threads(2, k) for k in (0, 1, 2, 3)] == [2, 2, 1, 1]
    assert [_run_threads(4, k) for k in (1, 2, 3)] == [4, 2, 1]
    # without numba's OpenMP layer the local workers keep one thread each, runs no count
    monkeypatch.setattr(runner, "_openmp_layer_loads", lambda: False)
    assert runner.local_worker_env() == WORKER_ENV
    assert runner._elastic_cores(runner.local_worker_env()) is None
    monkeypatch.setattr(runner, "_openmp_layer_loads", lambda: True)
    assert runner._elastic_cores(runner.local_worker_env()) == (
        runner.local_cores() if runner.local_cores() > 1 else None)


def test_adaptive_run_alone_takes_every_core_two_together_share_them(tmp_path):
    """Elastic threads (docs/runner.md): on the local cluster a run that starts while no other
    is in flight is given every core the workers may use as numba threads, two that start
    together half of them each; the thread count is not part of the digest."""
    log, cache_dir = tmp_path / "log", tmp_path / "cache"
    specs = make_specs(log, [50, 100, 200], sleep_s=0.1)
    seen = {}

    def on_result(tag, result):
        seen[tag] = result["numba_threads"]
        return [("b", specs[1]), ("c", specs[2])] if tag == "a" else []

    run_adaptive([("a", specs[0])], on_result, env_run, cache_dir=cache_dir, n_workers=2)
    cores = int(local_worker_env()["NUMBA_NUM_THREADS"])
    assert seen == {"a": cores, "b": max(1, cores // 2), "c": max(1, cores // 2)}
    cache = RunCache(cache_dir)
    assert [cache.record(s)["provenance"]["numba_threads"] for s in specs] == [
        cores, max(1, cores // 2), max(1, cores // 2)]


@pytest.mark.parametrize("caller", ["run_adaptive", "run_many"])
def test_run_left_alone_is_told_to_take_every_core(tmp_path, caller):
    """Two runs start together (a share of the cores each); when the short one is handed
    back the long one's threads file says every core, which its solver follows mid-run
    (stepper.follow_thread_source); the file is gone once the run is handed back. The same
    through run_adaptive and through a run_many batch."""
    from soilpen.identify.runner import THREADS_FILE

    cores = int(local_worker_env()["NUMBA_NUM_THREADS"])
    if cores < 2:
        pytest.skip("one core: nothing to share")
    log, cache_dir = tmp_path / "log", tmp_path / "cache"
    long_run, short_run = make_specs(log, [50, 100])
    long_run["sleep_s"], short_run["sleep_s"] = 20.0, 0.1
    if caller == "run_adaptive":
        seen = {}
        run_adaptive([("long", long_run), ("short", short_run)],
                     lambda tag, r: seen.update({tag: r}) or [], waits_for_more_threads,
                     cache_dir=cache_dir, n_workers=2)
        long_result = seen["long"]
    else:
        long_result = run_many([long_run, short_run], waits_for_more_threads,
                               cache_dir=cache_dir)[0]
    assert long_result["started_threads"] == cores // 2
    assert long_result["file_threads"] == cores  # told before its 20 s were up
    assert not (RunCache(cache_dir).root / input_digest(long_run) / THREADS_FILE).exists()
