"""Shared by the benchmark scripts: write a report to benchmarks/results/NAME (atomically, with
the provenance of the run) and print it."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

RESULTS = Path(__file__).parent / "results"


def write_report(name: str, report: dict[str, Any]) -> Path:
    """Add ``provenance`` to ``report``, write it as JSON to ``benchmarks/results/name`` and
    print it; returns the path."""
    from soilpen.io.results import atomic_write_text, provenance, to_jsonable

    report = {**report, "provenance": provenance()}
    RESULTS.mkdir(parents=True, exist_ok=True)
    text = json.dumps(to_jsonable(report), indent=2)
    out = RESULTS / name
    atomic_write_text(out, text + "\n")
    print(text)
    return out
