"""The runner's reversed worker keeps a run whose grid broke after its plateau window."""

from __future__ import annotations

import pytest

from soilpen.errors import MeshFailureError
from soilpen.identify.yield_curve import reversed_settings, trial_worker, usable_force_N
from soilpen.scenarios.reversed import ReversedSettings
from soilpen.scenarios.reversed_worker import reversed_spec, reversed_worker, usable_after_failure


def _spec(**overrides):
    # 335 m/s on m = 6 in a 4 d container to H/d = 2: a plateau from about H/d = 0.5, ended by
    # the reflections at about H/d = 0.94, and a long record after them (about 2 s of CPU)
    kw = reversed_settings(335.0, cells_per_radius=6, container_diameter_ratio=4.0,
                           final_depth_ratio=2.0) | {"threads": 1} | overrides
    return reversed_spec(ReversedSettings(**kw))


@pytest.fixture(scope="module")
def full_run(tmp_path_factory):
    results = reversed_worker(_spec(), tmp_path_factory.mktemp("full"))
    # the premise of the test: a plateau, ended by the reflections before the final depth
    assert results["completed"] and results["plateau_found"]
    assert results["reflection_depth_ratio"] < results["max_depth_ratio_reached"]
    return results


def test_a_failure_after_the_plateau_window_keeps_the_plateau(full_run, tmp_path):
    # stop the same run a few cycles before its end, after the reflections came back
    results = reversed_worker(_spec(max_cycles=full_run["cycles"] - 5), tmp_path)
    assert results["completed"] is False
    assert "cycles" in results["failure"]
    assert results["max_depth_ratio_reached"] > results["reflection_depth_ratio"]
    assert results["plateau_found"]
    assert results["plateau_reason"].startswith("run stopped at H/d = ")
    assert results["quasistationary_force_N"] == pytest.approx(
        full_run["quasistationary_force_N"], rel=1e-9)
    assert results["peak_force_N"] == full_run["peak_force_N"]


def test_a_late_failure_without_a_plateau_gives_the_estimate_and_says_so(full_run, tmp_path):
    # 300 m/s in a 5 d container: the reflections (H/d = 1.2) come before the transient has
    # decayed, no plateau; stopped at 3/4 of the record, the run gives the rule's estimate
    spec = _spec(velocity_m_s=300.0, container_diameter_m=0.1, container_length_m=0.1)
    complete = reversed_worker(spec, tmp_path / "complete")
    assert not complete["plateau_found"]
    spec["settings"]["max_cycles"] = int(0.75 * complete["cycles"])
    results = reversed_worker(spec, tmp_path / "stopped")
    assert results["completed"] is False and not results["plateau_found"]
    assert results["plateau_reason"].startswith("run stopped at H/d = ")
    assert results["quasistationary_force_N"] > 0.0


def test_an_early_failure_is_raised(full_run, tmp_path):
    with pytest.raises(MeshFailureError, match="cycles"):
        reversed_worker(_spec(max_cycles=max(1, full_run["cycles"] // 10)), tmp_path)
    # the partial folder is written all the same, and says why it stopped
    assert (tmp_path / "summary.json").exists()


def test_the_identifications_worker_returns_an_early_failure_with_no_force(full_run, tmp_path):
    """trial_worker: the same early failure is a result with no force (a broken trial of
    the slope search), the failure named, the partial record kept."""
    results = trial_worker(_spec(max_cycles=max(1, full_run["cycles"] // 10)), tmp_path)
    assert results["completed"] is False and "cycles" in results["failure"]
    assert results["quasistationary_force_N"] is None and results["window_force_N"] is None
    assert results["mean_face_pressure_Pa"] is None
    assert usable_force_N(results) is None
    assert (tmp_path / "history.nc").exists()
    # a run that gives its force is passed through as reversed_worker returns it
    late = trial_worker(_spec(max_cycles=full_run["cycles"] - 5), tmp_path / "late")
    assert usable_force_N(late) == pytest.approx(full_run["quasistationary_force_N"], rel=1e-9)


def test_usable_after_failure_needs_the_plateau_window_or_half_the_record():
    ok = {"plateau_found": True, "max_depth_ratio_reached": 1.2, "reflection_depth_ratio": 1.0,
          "quasistationary_force_N": 1.0e5}
    assert usable_after_failure(ok, 3.0)  # past the reflections
    assert not usable_after_failure(ok | {"max_depth_ratio_reached": 0.9}, 3.0)
    assert not usable_after_failure(ok | {"reflection_depth_ratio": None}, 3.0)
    assert not usable_after_failure(ok | {"plateau_found": False}, 3.0)
    # past half the final depth: the rule's plateau or estimate, as for a completed run
    est = ok | {"plateau_found": False, "reflection_depth_ratio": None}
    assert usable_after_failure(est, 2.0)
    assert not usable_after_failure(est | {"max_depth_ratio_reached": 0.9}, 2.0)
    assert not usable_after_failure(est | {"quasistationary_force_N": float("nan")}, 2.0)
    assert not usable_after_failure(est | {"max_depth_ratio_reached": None}, 2.0)
