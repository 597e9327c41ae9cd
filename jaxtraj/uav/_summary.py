"""Statistics of a study's rows, per configuration: how often it succeeds and what it costs.

:func:`summarise` groups the tidy rows (one per run, :data:`jaxtraj.uav.RUN_COLUMNS`) by
configuration, :data:`GROUP` (guess level, method, initialisation, constraints), over the
worlds, and gives per group:

* the success rate ``ok / runs`` with its Wilson score interval at 95 % (:func:`wilson_interval`;
  it stays inside [0, 1] and is honest at 0 and 100 %, where the normal approximation collapses);
* the median and 90th percentile of the wall time, the IPOPT iterations and the refinement
  iterations, over **all** runs, failed ones included (a failure costs its time too; a run
  capped by ``time_limit_s`` counts with its cap);
* the median and the smallest dense clearance (m) of the successful runs;
* the failures by stop reason.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .._output import write_text
from ._study import markdown_table, write_csv

__all__ = ["GROUP", "SUMMARY_COLUMNS", "summarise", "wilson_interval", "write_tables"]

#: the configuration a summary row stands for
GROUP = ("level", "method", "init", "constr")
SUMMARY_COLUMNS = (
    *GROUP, "runs", "ok", "success_rate", "success_low", "success_high", "time_median_s", "time_p90_s",
    "ipopt_median", "ipopt_p90", "refinements_median", "refinements_p90", "clearance_median_m", "clearance_min_m",
    "failures",
)  # fmt: skip
#: z of the two-sided 95 % interval
Z95 = 1.959963984540054


def wilson_interval(successes: int, trials: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval ``(low, high)`` of a binomial proportion; ``(nan, nan)`` for no trials."""
    if not 0 <= successes <= trials:
        raise ValueError(f"need 0 <= successes <= trials, got {successes}, {trials}")
    if trials == 0:
        return math.nan, math.nan
    p, n = successes / trials, trials
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def _quantiles(values: Sequence[float]) -> tuple[float, float]:
    """Median and 90th percentile of the finite ``values`` (linear interpolation); NaN if none."""
    v = np.asarray([x for x in values if isinstance(x, (int, float)) and math.isfinite(x)], dtype=float)
    if v.size == 0:
        return math.nan, math.nan
    return float(np.percentile(v, 50)), float(np.percentile(v, 90))


def summarise(rows: Sequence[dict], by: Sequence[str] = GROUP) -> list[dict]:
    """One summary row per configuration (:data:`SUMMARY_COLUMNS`), in order of first appearance."""
    groups: dict[tuple, list[dict]] = {}
    for row in rows:
        groups.setdefault(tuple(row[k] for k in by), []).append(row)
    summary = []
    for key, runs in groups.items():
        ok = [r for r in runs if r["status"] == "ok"]
        low, high = wilson_interval(len(ok), len(runs))
        time_median, time_p90 = _quantiles([r["total_s"] for r in runs])
        ipopt_median, ipopt_p90 = _quantiles([r["ipopt_iterations"] for r in runs])
        refine_median, refine_p90 = _quantiles([r["iterations"] for r in runs])
        clearance = [r["min_clearance_dense"] for r in ok]
        finite = [c for c in clearance if isinstance(c, float) and math.isfinite(c)]
        reasons = Counter(str(r["status"]).split(":")[0] for r in runs if r["status"] != "ok")
        summary.append({
            **dict(zip(by, key)),
            "runs": len(runs),
            "ok": len(ok),
            "success_rate": len(ok) / len(runs),
            "success_low": low,
            "success_high": high,
            "time_median_s": time_median,
            "time_p90_s": time_p90,
            "ipopt_median": ipopt_median,
            "ipopt_p90": ipopt_p90,
            "refinements_median": refine_median,
            "refinements_p90": refine_p90,
            "clearance_median_m": _quantiles(finite)[0],
            "clearance_min_m": min(finite) if finite else math.nan,
            "failures": " ".join(f"{k}:{n}" for k, n in sorted(reasons.items())),
        })  # fmt: skip
    return summary


def write_tables(out: str | Path, rows: Sequence[dict], columns: Sequence[str]) -> tuple[list[dict], list[Path]]:
    """Write a study's tables into ``out``: ``runs.csv`` (the tidy table, one row per run with
    ``columns``), ``summary.csv`` and ``summary.md`` (:func:`summarise`). Returns the summary and
    the paths."""
    out = Path(out)
    summary = summarise(rows)
    write_csv(rows, out / "runs.csv", columns)
    write_csv(summary, out / "summary.csv", SUMMARY_COLUMNS)
    write_text(out / "summary.md", markdown_table(summary, SUMMARY_COLUMNS) + "\n")
    return summary, [out / "runs.csv", out / "summary.csv", out / "summary.md"]
