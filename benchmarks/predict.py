"""Speed of model against recording: one trial predicted after the NLP is built, and the
identification of two weights over ten trials (default system, N = 100, compiled NLP).

Ten synthetic trials of 1-3 are made from the mix ``torque_change + min_jerk`` (scaled at the
single-term rest-to-rest optima, weight 0.3 on min_jerk) with the default noise model. Then:

1. ``predict_trial`` of trial 1 (builds, and with a C compiler compiles, the NLP once), then of
   trials 2..6 with the NLP built, from the quintic guess and warm-started from trial 1's
   prediction: the boundary state enters as bounds, nothing is rebuilt; target: under 1 s each;
2. ``identify(terms=["torque_change", "min_jerk"])`` over the ten trials (default grid of 9
   weights, each inner solve warm-started from its nearest solved grid point with IPOPT's
   multipliers, `bimanual.identification_grid`; ``--no-warm-start``: all from the quintic
   guess); target: under 20 s (issue 25). It prints the solves by how they started, with their
   iterations. The compilation of its NLP (once per system, terms and N, cached on disk) is
   timed apart. ``--check-cold`` runs the identification again with every solve cold and prints
   the largest relative difference of the objectives, solve by solve, and of the weights.

    python benchmarks/predict.py [--trials 10] [--nodes 100] [--no-compile] [--no-warm-start]
                                 [--check-cold]
"""

from __future__ import annotations

import argparse
import contextlib
import os
import statistics
import tempfile
import time
from pathlib import Path

import bimanual as bm
from bimanual.experiment import analyze, load_trials, simulate_trials
from bimanual.fit import substeps_for


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=10)
    parser.add_argument("--nodes", type=int, default=100)
    parser.add_argument("--no-compile", action="store_true")
    parser.add_argument("--no-warm-start", action="store_true")
    parser.add_argument("--check-cold", action="store_true")
    args = parser.parse_args()
    compile_ = not args.no_compile
    system = bm.BimanualSystem.default()
    task = bm.Task.between_targets(1, 3)
    opts = dict(nodes=args.nodes, compile=compile_)
    j_tc = bm.solve(system, task, cost="torque_change", **opts).objective
    j_mj = bm.solve(system, task, cost="min_jerk", **opts).objective
    mix = bm.solve(system, task, cost={"torque_change": 0.7 / j_tc, "min_jerk": 0.3 / j_mj}, **opts)
    folder = Path(tempfile.mkdtemp(prefix="bimanual-bench-"))
    simulate_trials(mix, folder, trials=args.trials, seed=7)
    trials = analyze(load_trials(folder / "*.csv"), motion="1-3").trials
    substeps = substeps_for([t.offset - t.onset for t in trials], args.nodes)
    print(f"{len(trials)} trials of 1-3 in {folder} (N = {args.nodes}, substeps {substeps})")

    started = time.perf_counter()
    first = bm.predict_trial(system, trials[0], substeps=substeps, **opts)
    print(
        f"first prediction (builds the NLP): {time.perf_counter() - started:.2f} s "
        f"(build {first.solution.build_time:.2f} s, solve {first.solution.solve_time:.2f} s)"
    )
    totals, solves, rebuilt = [], [], []
    for trial in trials[1:6]:
        started = time.perf_counter()
        fit = bm.predict_trial(system, trial, substeps=substeps, **opts)
        totals.append(time.perf_counter() - started)
        solves.append(fit.solution.solve_time)
        rebuilt.append(not fit.solution.options["warm_build"])
        assert fit.solution.status == "solved", fit.solution.message
    print(
        f"one trial predicted with the NLP built (quintic guess): median "
        f"{statistics.median(totals):.3f} s (max {max(totals):.3f} s; solve median "
        f"{statistics.median(solves):.3f} s; rebuilt: {any(rebuilt)}) -- target < 1 s"
    )
    totals, solves = [], []
    for trial in trials[1:6]:
        started = time.perf_counter()
        fit = bm.predict_trial(system, trial, substeps=substeps, warm_start=first.solution, **opts)
        totals.append(time.perf_counter() - started)
        solves.append(fit.solution.solve_time)
    print(
        f"the same, warm-started from trial 1's prediction: median "
        f"{statistics.median(totals):.3f} s (max {max(totals):.3f} s; solve median "
        f"{statistics.median(solves):.3f} s)"
    )

    terms = ["torque_change", "min_jerk"]
    started = time.perf_counter()
    bm.solve(
        system,
        bm.Task.from_trial(trials[0]),
        cost={t: 1.0 for t in terms},
        substeps=substeps,
        **opts,
    )
    print(f"NLP of the mix built (compiled once, cached): {time.perf_counter() - started:.1f} s")
    warm = not args.no_warm_start
    started, cpu = time.perf_counter(), time.process_time()
    with counted_solves() as solves:
        result = bm.identify(
            system, trials, terms=terms, substeps=substeps, warm_start=warm, **opts
        )
    elapsed, cpu = time.perf_counter() - started, time.process_time() - cpu
    weights = ", ".join(f"{k} {v:.3f}" for k, v in result.weights.items())
    ci = result.ci95["min_jerk"]
    print(
        f"identify 2 weights over {len(trials)} trials: {elapsed:.1f} s -- target < 20 s "
        f"(CPU {cpu:.1f} s, load average {os.getloadavg()[0]:.1f})\n"
        f"  weights {weights} (generated with min_jerk 0.3; 95 % CI of min_jerk "
        f"[{ci[0]:.3f}, {ci[1]:.3f}]); fit error {result.fit_error:.4g}, "
        f"leave-one-out {result.loo_error:.4g}\n  {result.identifiability['message']}"
    )
    print_starts(solves)
    if args.check_cold:
        with counted_solves() as cold:
            again = bm.identify(
                system, trials, terms=terms, substeps=substeps, warm_start=not warm, **opts
            )
        difference = max(
            abs(a.objective - b.objective) / abs(b.objective) for a, b in zip(solves, cold)
        )
        moved = max(abs(result.weights[t] - again.weights[t]) for t in terms)
        print(
            f"warm_start={warm} against warm_start={not warm}: {len(solves)} solves each, "
            f"largest relative difference of the objectives {difference:.2e}, of the "
            f"weights {moved:.2e} (absolute)"
        )
        print_starts(cold)


@contextlib.contextmanager
def counted_solves():
    """Every solve of the identification (its grid's and its fits'), in order."""
    import bimanual.identification as identification
    import bimanual.identification_grid as grid

    solves: list = []
    solve = grid.solve

    def counting(*args, **kwargs):
        solves.append(solve(*args, **kwargs))
        return solves[-1]

    grid.solve = identification.solve = counting
    try:
        yield solves
    finally:
        grid.solve = identification.solve = solve


def print_starts(solves: list) -> None:
    """The solves by how they started (``options["warm_start"]``), with their iterations."""
    for kind in ("cold", "primal", "primal-dual"):
        some = [s for s in solves if s.options.get("warm_start") == kind]
        if some:
            iterations = [s.iterations for s in some]
            print(
                f"  {kind}: {len(some)} solves, iterations median "
                f"{statistics.median(iterations):g} (sum {sum(iterations)}), solver "
                f"{sum(s.solve_time for s in some):.1f} s"
            )


if __name__ == "__main__":
    main()
