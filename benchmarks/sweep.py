"""Wall time of a sweep: 10 subjects x 12 motions x 2 handle masses = 240 cases, 2 workers.

The subjects are made up (statures 1.55-1.95 m, BMI 23), written as TOML files into a
temporary folder; the results and the NLP cache go to fresh temporary folders, so the time
includes whatever the compile policy compiles (``--cache DIR``: a cache an earlier run filled,
whose library is reused; the time is then that of the solves): with ``auto``, one library for
all cases (the ten subjects, both masses and every motion share the arm structure, the cost and
the substeps; their numbers are NLP parameters), compiled once on the client while the workers
solve without it, then shipped to the workers, whose remaining cases solve compiled. The end
grip is 25 N: with 10 N (the default) friction at mu = 1 cannot hold the 1.95 kg handle
(19.1 N), and those cases would end ``infeasible`` at once, before any iteration. Each case
starts from the nearest solved case of its task (one motion: `bimanual.sweeps.run`) unless
``--no-warm-start``; the script prints the cases by how they started, with their iterations.
Target: under 60 s on the 2-core machine (issue 25).

    python benchmarks/sweep.py [--workers 2] [--nodes 100] [--compile auto|true|false]
                               [--no-warm-start] [--cache DIR]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--nodes", type=int, default=100)
    parser.add_argument("--subjects", type=int, default=10)
    parser.add_argument(
        "--fint", type=float, default=25.0, help="end grip [N]; 1.95 kg needs >= 19.1 N at mu = 1"
    )
    parser.add_argument("--compile", default="auto", choices=("auto", "true", "false"))
    parser.add_argument("--no-warm-start", action="store_true")
    parser.add_argument(
        "--cache", metavar="DIR", help="NLP cache to use (default: a fresh one, compiled into)"
    )
    args = parser.parse_args()
    root = Path(tempfile.mkdtemp(prefix="bimanual-sweep-bench-"))
    # a cold cache unless --cache, inherited by the workers
    os.environ["BIMANUAL_CACHE"] = args.cache or str(root / "cache")

    import bimanual as bm

    for k, height in enumerate(np.linspace(1.55, 1.95, args.subjects)):
        text = f'name = "s{k:02d}"\nheight_m = {height:.3f}\nmass_kg = {23 * height**2:.1f}\n'
        (root / "subjects").mkdir(exist_ok=True)
        (root / "subjects" / f"s{k:02d}.toml").write_text(text)
    compile_ = {"auto": "auto", "true": True, "false": False}[args.compile]
    spec = bm.SweepSpec(
        subjects=[str(root / "subjects" / "*.toml")],
        motions="all",
        masses=[0.85, 1.95],
        nodes=args.nodes,
        compile=compile_,
        fint=args.fint,
    )
    started = time.perf_counter()
    table = bm.sweep(
        None,
        spec,
        out=root / "out",
        workers=args.workers,
        progress=True,
        **({"warm_start": False} if args.no_warm_start else {}),
    )
    wall = time.perf_counter() - started
    counts = table["status"].value_counts().to_dict()
    solved = table[table["status"] == "solved"]
    print(
        f"{len(table)} cases in {wall:.1f} s wall ({wall / len(table):.2f} s per case), "
        f"{args.workers} workers, N = {args.nodes}, compile = {args.compile}, fint = {args.fint:g} N"
    )
    print(f"status: {counts}")
    print(
        f"per solved case: solve {solved['solve_time_s'].median():.2f} s median, "
        f"wall on the worker {solved['wall_time_s'].median():.2f} s median, "
        f"sum of worker wall times {table['wall_time_s'].sum():.1f} s; "
        f"compiled cases {int(table['compiled'].sum())}"
    )
    for compiled, rows in solved.groupby("compiled"):
        print(
            f"  {'compiled' if compiled else 'not compiled'}: {len(rows)} cases, solve "
            f"{rows['solve_time_s'].median():.2f} s median"
        )
    for kind, rows in (
        solved.groupby("options.warm_start") if "options.warm_start" in solved else []
    ):
        print(
            f"  started {kind}: {len(rows)} cases, iterations median "
            f"{rows['iterations'].median():g} (sum {int(rows['iterations'].sum())})"
        )
    if table["build_time_s"].notna().any():  # the client's case: its build holds the compile
        print(f"compile on the client (its case's build): {table['build_time_s'].max():.1f} s")
    print(f"target: under 60 s -> {'met' if wall < 60 else f'missed by {wall - 60:.0f} s'}")
    print(f"table: {root / 'out' / 'results.parquet'}")


if __name__ == "__main__":
    main()
