"""Twin experiment with the real solver, tiny: 2 velocities, m = 4.

Data are made by the solver from the dry_sand preset with a LINEAR yield curve (mu = 0.9),
which the broken line can represent exactly; the identification starts from the linear form
mu = 1 on the SAME grid and settings and must recover the true sigma_y at its node pressures
within 5 % and the linear form fitted to them must give back mu within 10 %. The trials of one
velocity share the H/d window of its first trial, so the force is continuous in the slope (with
each trial's own plateau rule the search at 150 m/s did not converge: the rule found a plateau
for mu = 0.85 and 0.95 but not for 0.9, and the force jumped). A saturating truth is not
represented exactly by the broken line (a run samples the yield curve over a range of
pressures, not only at the mean face pressure): that full twin experiment (5 velocities,
fitted parameters) is ``benchmarks/identification_demo.py twin``.
"""

from __future__ import annotations

import pytest

from soilpen.identify.runner import run_adaptive
from soilpen.identify.synthetic import simulate_truth
from soilpen.identify.yield_curve import (
    SequentialIdentification,
    evaluate_yield,
    fit_linear,
    identify_yield_curves,
    reversed_settings,
    reversed_worker,
)
from soilpen.soil.model import LinearYield
from soilpen.soil.presets import get_preset

VELOCITIES = (150.0, 275.0)
TRUE_YIELD = LinearYield(sigma0_Pa=0.01e6, mu=0.9)


@pytest.mark.slow
def test_twin_experiment_recovers_yield_nodes_on_same_grid(tmp_path):
    truth_mat = get_preset("dry_sand").with_yield(TRUE_YIELD)
    cache = tmp_path / "cache"
    truth = simulate_truth(VELOCITIES, cells_per_radius=4, material=truth_mat,
                           cache_dir=cache,
                           scheduler_address="synchronous")
    targets = [t["results"]["quasistationary_force_N"] for t in truth]
    base = [reversed_settings(v, cells_per_radius=4) for v in VELOCITIES]
    ident = SequentialIdentification(VELOCITIES, targets, base, truth_mat, sigma0_Pa=0.01e6,
                                     initial_slope=1.0, delta=0.005)

    def run(jobs, on_result, label, priority):
        return run_adaptive(jobs, on_result, reversed_worker, cache_dir=cache,
                            scheduler_address="synchronous", label=label, priority=priority)

    out = identify_yield_curves({"mean": ident}, run)["mean"]
    assert out.all_converged, [n.status for n in out.nodes]
    for node in out.nodes:
        exact = float(evaluate_yield(TRUE_YIELD, node.pressure_Pa))
        assert node.yield_stress_Pa == pytest.approx(exact, rel=0.05), node
    # the linear form fitted to the nodes gives back the true mu within 10 %
    fitted = fit_linear(out.pressure_Pa, out.yield_stress_Pa, sigma0_Pa=0.01e6)
    assert fitted.mu == pytest.approx(TRUE_YIELD.mu, rel=0.10)
