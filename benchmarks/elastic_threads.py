"""Wall time of an identification's trial run on 1 or 2 numba threads, alone or beside another.

Run: python benchmarks/elastic_threads.py [--repeats 2] [--m 20]
The local cluster's runs get ``cores // runs in flight`` numba threads on passive OpenMP
(docs/runner.md, "Threads of a run"). This measures what that choice rests on: one trial of an
identification (flat head, 100 m/s, the dry_sand preset, the m graded 1.05 grid of a 10 d
container, one-step cycle at cfl 0.6, to H/d 1.12 with the force over H/d 0.6-1.12) run in
fresh processes, one or two at once, with 1 or 2 threads each, on the OpenMP layer with
``OMP_WAIT_POLICY=PASSIVE`` and on workqueue. Each process first runs a short version of the
trial (the compiled kernels loaded from numba's cache, the threads started), then the timed
one. Every case must give the same force to the bit. Writes
benchmarks/results/elastic_threads_m{m}.json.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
#: (label, layer, threads of each run started together)
CASES = [
    ("one run, 1 thread", "omp", [1]),
    ("one run, 2 threads", "omp", [2]),
    ("one run, 2 threads, workqueue", "workqueue", [2]),
    ("two runs, 1 thread each", "omp", [1, 1]),
    ("two runs, 2 threads each", "omp", [2, 2]),
    ("two runs, 2 threads and 1", "omp", [2, 1]),
]


def trial_spec(m: int, final_depth_ratio: float = 1.12) -> dict:
    from soilpen.identify.yield_curve import reversed_settings, reversed_spec, windowed_settings
    from soilpen.soil.presets import get_preset

    base = reversed_settings(100.0, cells_per_radius=m, grading=1.05, cfl=0.6,
                             time_integration="hancock")
    window = (min(0.6, 0.5 * final_depth_ratio), final_depth_ratio)
    return reversed_spec(windowed_settings(base, window), get_preset("dry_sand"))


def child(m: int, threads: int) -> None:
    import numba

    from soilpen.identify.yield_curve import trial_worker

    numba.set_num_threads(threads)
    with tempfile.TemporaryDirectory() as tmp:
        trial_worker(trial_spec(m, 0.05), Path(tmp) / "warm")
        start = time.perf_counter()
        res = trial_worker(trial_spec(m), Path(tmp) / "run")
        wall = time.perf_counter() - start
    print(json.dumps({"wall_s": wall, "threads": numba.get_num_threads(),
                      "layer": numba.threading_layer(), "cycles": res["cycles"],
                      "window_force_N": res["window_force_N"]}))


def run_case(m: int, layer: str, threads: list[int]) -> list[dict]:
    env = {**os.environ, "NUMBA_THREADING_LAYER": layer, "NUMBA_NUM_THREADS": "2",
           "OMP_WAIT_POLICY": "PASSIVE", "OMP_NUM_THREADS": "1"}
    procs = [subprocess.Popen([sys.executable, __file__, "--child", str(t), "--m", str(m)],
                              env=env, stdout=subprocess.PIPE, text=True) for t in threads]
    out = []
    for p in procs:
        stdout, _ = p.communicate()
        if p.returncode != 0:
            raise SystemExit(f"child failed with exit code {p.returncode}")
        out.append(json.loads(stdout.strip().splitlines()[-1]))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--m", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--child", type=int, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child is not None:
        child(args.m, args.child)
        return
    rows = []
    for label, layer, threads in CASES:
        for repeat in range(args.repeats):
            runs = run_case(args.m, layer, threads)
            rows.append({"case": label, "layer": layer, "repeat": repeat, "runs": runs})
            print(f"{label:34s} " + "  ".join(f"{r['wall_s']:6.2f} s ({r['threads']} thr, "
                                              f"{r['layer']})" for r in runs), flush=True)
    forces = {r["window_force_N"] for row in rows for r in row["runs"]}
    if len(forces) != 1:
        raise SystemExit(f"the cases disagree on the force: {sorted(forces)}")
    from soilpen.io.results import atomic_write_text, provenance

    out = HERE / "results" / f"elastic_threads_m{args.m}.json"
    atomic_write_text(out, json.dumps({"m": args.m, "rows": rows, "force_N": forces.pop(),
                                       "provenance": provenance()}, indent=1))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
