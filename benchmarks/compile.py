"""Cold compile of the planar NLP's kernel library (default system; the cost of ``--cost``).

For ``--nodes N`` and ``--duration T`` (so ``substeps = ceil(T / (N 0.01))`` RK4 steps per
interval, `bimanual.ocp.default_substeps`, unless ``--substeps``): the time to build the
interval's SX units, the size of their generated C code (each unit and all), the time of
the compile (``gcc``, `bimanual.nlp_cache.COMPILER_FLAGS`) and the size of the library, in a
fresh cache folder. The units hold one interval's pieces, so the C code depends neither on
``N`` nor on the substeps (the units are those of one RK4 substep). Then, with ``--reuse N2
[N3 ...]``, the solve of motion 1-3 at ``N``, then at each ``N2``, in the same cache: each loads
that library (no compile: the cache still holds one library).

Peak memory is the process's (gcc included) as ``/usr/bin/time -v`` reports it:

    /usr/bin/time -v python benchmarks/compile.py --nodes 100 --duration 1.0
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import casadi as ca


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nodes", type=int, default=100)
    parser.add_argument("--duration", type=float, default=1.0)
    parser.add_argument("--substeps", type=int, default=None)
    parser.add_argument("--cost", default="torque_change", help='e.g. "torque_change+0.1*min_jerk"')
    parser.add_argument("--reuse", type=int, nargs="*", default=[], help="then solve at these N")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="bimanual-compile-") as cache:
        os.environ["BIMANUAL_CACHE"] = cache
        os.environ["BIMANUAL_BACKGROUND_COMPILE"] = "0"
        from bimanual import nlp_cache, solve
        from bimanual.costs import parse_cost, with_regularization
        from bimanual.ocp import OcpOptions, default_substeps
        from bimanual.planar_nlp import IntervalModel, ShootingProblem, planar_options
        from bimanual.system import BimanualSystem
        from bimanual.task import Task

        system = BimanualSystem.default()
        weights = with_regularization(parse_cost(args.cost))
        substeps = args.substeps or default_substeps(args.duration, args.nodes)
        # the options as a solve resolves them (joint limits, grip model): the units it loads
        options = planar_options(OcpOptions(nodes=args.nodes, substeps=substeps, compile=False))
        started = time.perf_counter()
        units = IntervalModel(system, weights, options).units()
        build = time.perf_counter() - started
        print(
            f"{args.cost}, N = {args.nodes}, T = {args.duration:g} s: {substeps} RK4 substep(s) "
            "per interval"
        )
        print(f"  units built (SX)        {build:8.2f} s")
        with tempfile.TemporaryDirectory() as folder:
            total = 0
            for function in units:
                generator = ca.CodeGenerator("one.c", {"with_header": False})
                generator.add(function)
                size = Path(generator.generate(folder + os.sep)).stat().st_size
                total += size
                print(f"    {function.name():<34} {size / 1e6:8.3f} MB of C")
            generator = ca.CodeGenerator("nlp.c", {"with_header": False})
            for function in units:
                generator.add(function)
            source = Path(generator.generate(folder + os.sep)).stat().st_size
        print(f"  generated C, one file    {source / 1e6:8.3f} MB")
        key = ShootingProblem(system, weights, options).cache_key()
        library = nlp_cache.cache_dir() / f"nlp_{key}.so"
        library.parent.mkdir(parents=True, exist_ok=True)
        started = time.perf_counter()
        reason = nlp_cache.build_library(units, library, "the NLP's kernels")
        compile_time = time.perf_counter() - started
        if reason:
            raise SystemExit(reason)
        print(f"  compile (gcc {' '.join(nlp_cache.COMPILER_FLAGS)})       {compile_time:8.2f} s")
        print(
            f"  library                  {library.stat().st_size / 1e6:8.3f} MB  ({library.name})"
        )
        for nodes in [args.nodes, *args.reuse] if args.reuse else []:
            duration = args.duration
            task = Task.between_targets(1, 3, duration=duration)
            started = time.perf_counter()
            solution = solve(system, task, cost=args.cost, nodes=nodes, compile=True)
            libraries = sorted(p.name for p in Path(cache).glob("nlp_*.so"))
            print(
                f"  solve N = {nodes}, T = {duration:g} s: compiled {solution.options['compiled']},"
                f" {time.perf_counter() - started:.2f} s (build and solve), {solution.status}, "
                f"objective {solution.objective!r}, {solution.iterations} iterations; "
                f"libraries in the cache: {libraries}"
            )


if __name__ == "__main__":
    main()
