"""What the slope searches on record did after a lower slope raised the force above the target.

Run: python benchmarks/slope_search_record.py [FILES...]
     (default: benchmarks/results/*summary*.json)

For every distinct node search in the identifications' summaries, its recorded trials are fed
in their order to today's SlopeSearch: the searches that the rule "force rises as the slope
falls" (every trial above the target, a step down in the slope raised the force by more than
delta) would have ended before their last trial, how many of them reached their target
afterwards, how many runs they spent after that point, and where the best misfit kept got
better after it; summaries of identifications made with the rule are left out. Prints JSON.
"""

from __future__ import annotations

import glob
import json
import sys
from pathlib import Path

RULE = "force rises as the slope falls"


def main() -> None:
    from soilpen.identify.yield_curve import SlopeSearch

    files = sys.argv[1:] or sorted(glob.glob(str(Path(__file__).parent / "results"
                                                 / "*summary*.json")))
    seen: set = set()
    hit = converged_after = runs_after = 0
    improved = []
    with_rule = []
    for name in files:
        results = json.loads(Path(name).read_text()).get("results", {})
        delta = results.get("delta", 0.02)
        all_nodes = [n for nodes in (results.get("nodes") or {}).values() for n in nodes]
        if any(n["status"].startswith(RULE) for n in all_nodes):
            with_rule.append(Path(name).name)  # made with the rule: nothing to learn
            continue
        for series, nodes in (results.get("nodes") or {}).items():
            for node in nodes:
                trials, target = node["trials_slope_force_N"], node["target_force_N"]
                key = (round(target, 3), tuple(map(tuple, trials)))
                if key in seen or not trials:
                    continue
                seen.add(key)
                # the recorded trials fed to today's search: where would it have stopped?
                search = SlopeSearch(target_N=target, alpha_start=trials[0][0], delta=delta,
                                     max_evaluations=len(trials) + 1)
                stop = None
                for index, (alpha, force) in enumerate(trials):
                    search.feed(alpha, force)
                    if search.finished:
                        stop = index
                        break
                if stop is None or not search.status.startswith(RULE):
                    continue
                k = stop
                hit += 1
                runs_after += len(trials) - (k + 1)
                converged_after += bool(node["converged"])
                best_then = min(abs(f / target - 1) for _, f in trials[:k + 1])
                if abs(node["relative_error"]) < best_then - 1e-12:
                    improved.append({"file": Path(name).name, "series": series,
                                     "velocity_m_s": node["velocity_m_s"],
                                     "best_misfit_then": best_then,
                                     "best_misfit_at_end": abs(node["relative_error"])})
    print(json.dumps({"files": len(files), "files_made_with_the_rule": with_rule,
                      "distinct_node_searches": len(seen),
                      "searches_at_the_point": hit, "converged_after_it": converged_after,
                      "runs_spent_after_it": runs_after, "best_misfit_improved_after_it":
                      improved}, indent=2))


if __name__ == "__main__":
    main()
