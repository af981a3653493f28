"""What the slope searches on record did after a lower slope raised the force above the target.

Run: python benchmarks/slope_search_record.py [FILES...]
     (default: benchmarks/results/*summary*.json)

For every distinct node search in the identifications' summaries (the trials of each node):
the searches whose trials were all above the target when a step down in the slope raised the
force by more than delta (the rule that now ends a search, SlopeSearch "force rises as the
slope falls"), how many of them reached their target afterwards, how many runs they spent
after that point, and where the best misfit kept got better after it. Prints JSON.
"""

from __future__ import annotations

import glob
import json
import sys
from pathlib import Path


def main() -> None:
    files = sys.argv[1:] or sorted(glob.glob(str(Path(__file__).parent / "results"
                                                 / "*summary*.json")))
    seen: set = set()
    hit = converged_after = runs_after = 0
    improved = []
    for name in files:
        results = json.loads(Path(name).read_text()).get("results", {})
        delta = results.get("delta", 0.02)
        for series, nodes in (results.get("nodes") or {}).items():
            for node in nodes:
                trials, target = node["trials_slope_force_N"], node["target_force_N"]
                key = (round(target, 3), tuple(map(tuple, trials)))
                if key in seen:
                    continue
                seen.add(key)
                for k in range(1, len(trials)):
                    if not all(f > target * (1 + delta) for _, f in trials[:k + 1]):
                        break
                    (a0, f0), (a1, f1) = trials[k - 1], trials[k]
                    if a1 < a0 and f1 > f0 * (1 + delta):
                        hit += 1
                        runs_after += len(trials) - (k + 1)
                        converged_after += bool(node["converged"])
                        best_then = min(abs(f / target - 1) for _, f in trials[:k + 1])
                        if abs(node["relative_error"]) < best_then - 1e-12:
                            improved.append({"file": Path(name).name, "series": series,
                                             "velocity_m_s": node["velocity_m_s"],
                                             "best_misfit_then": best_then,
                                             "best_misfit_at_end": abs(node["relative_error"])})
                        break
    print(json.dumps({"files": len(files), "distinct_node_searches": len(seen),
                      "searches_at_the_point": hit, "converged_after_it": converged_after,
                      "runs_spent_after_it": runs_after, "best_misfit_improved_after_it":
                      improved}, indent=2))


if __name__ == "__main__":
    main()
