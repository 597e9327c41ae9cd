"""Compare two convergence grids run by ``bench_convergence.py`` (e.g. on two CPUs) row by row.

A run is *identical* in both when its status, the IPOPT iterations of every refinement step and
the criterion (all 17 digits as the CSV holds them) agree; otherwise the table lists both. The
second file may hold a subset of the first's runs (``--worlds``).

    python bench/compare_convergence.py bench/results/convergence.csv other.csv [--labels Xeon EPYC]
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

KEY = ("world", "init", "level", "method")


def read(path: Path) -> dict[tuple[str, ...], dict[str, str]]:
    with open(path, newline="") as f:
        return {tuple(row[k] for k in KEY): row for row in csv.DictReader(f)}


def compare(first: dict, second: dict, labels: tuple[str, str]) -> str:
    """Markdown: how many of ``second``'s runs are identical in ``first``, and the others side by side."""
    missing = [k for k in second if k not in first]
    if missing:
        raise SystemExit(f"compare_convergence: {'/'.join(missing[0])} is not in the first file")
    fields = ("status", "steps", "criterion")
    differ = [k for k in second if any(first[k][f] != second[k][f] for f in fields)]
    a, b = labels
    ok = [sum(rows[k]["status"] == "ok" for k in second) for rows in (first, second)]
    its = [sum(int(rows[k]["ipopt_iterations"]) for k in second) for rows in (first, second)]
    lines = [
        f"{len(second) - len(differ)} of {len(second)} runs identical (status, IPOPT iterations of every step, "
        f"criterion to 17 digits); ok: {a} {ok[0]}, {b} {ok[1]}; IPOPT iterations: {a} {its[0]}, {b} {its[1]}.",
    ]
    if differ:
        lines += ["", f"| world | init | level | method | {a} steps | {b} steps | {a} J | {b} J | {b} status |",
                  "|" + "---|" * 9]  # fmt: skip
        for k in differ:
            x, y = first[k], second[k]
            lines.append(f"| {' | '.join(k)} | {x['steps']} | {y['steps']} | {float(x['criterion']):.12g} "
                         f"| {float(y['criterion']):.12g} | {y['status']} |")  # fmt: skip
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("first", type=Path)
    parser.add_argument("second", type=Path)
    parser.add_argument("--labels", nargs=2, default=("first", "second"), metavar=("A", "B"))
    args = parser.parse_args(argv)
    for path in (args.first, args.second):
        if not path.is_file():
            parser.error(f"no such file: {path}")
    print(compare(read(args.first), read(args.second), tuple(args.labels)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
