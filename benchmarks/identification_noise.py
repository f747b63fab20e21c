"""How sensor noise moves the identified weights: recovery of a known cost mix, with and without
the noise model's sensor noise, at two cutoffs of the analysis filter, over several seeds.

Trials of 1-3 are made from the mix ``(1 - w) J_tc / J_tc* + w J_mj / J_mj*`` (``J*`` the
single-term rest-to-rest optima, ``w = 0.6``) with durations, amplitudes and end points held
exactly (only the sensors are noisy, or not at all). By Bellman's principle the stretch of that
optimum between onset and offset is the optimum of the same mix with that stretch's end states;
in the units of `bimanual.identify` (each term scaled at its own optimum on the stretch) its
weight becomes

    w' = r / (1 + r),   r = w / (1 - w) * (J_mj*(stretch) / J_mj*) / (J_tc*(stretch) / J_tc*),

printed per run as ``expected`` (the mean over the trials). Without sensor noise the identified
weight is ``w'`` up to the grid; with it, the boundary state measured at onset and offset (above
all the acceleration, about 10 % off in x and y and 13 % in phi at 7.5 Hz) moves the optimum of
every trial, and the identified weight scatters around ``w'``. A lower cutoff measures the
boundary state with less noise (and smooths the profiles more).

    python benchmarks/identification_noise.py [--seeds 5] [--trials 4] [--nodes 20] [--resolution 4]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import bimanual as bm
from bimanual.experiment import NoiseModel, analyze, load_trials, simulate_trials
from bimanual.experiment.analysis import AnalysisOptions

WEIGHT = 0.6
HELD = dict(duration_sd=0.0, amplitude_sd=0.0, endpoint_bias_m=(0.0, 0.0), endpoint_sd_m=0.0)
SILENT = dict(pose_noise=(0.0, 0.0, 0.0), force_noise_N=0.0, moment_noise_Nm=0.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--trials", type=int, default=4)
    parser.add_argument("--nodes", type=int, default=20)
    parser.add_argument("--resolution", type=int, default=4)
    args = parser.parse_args()
    opts = dict(nodes=args.nodes, substeps=2, compile=False)
    system = bm.BimanualSystem.default()
    task = bm.Task.between_targets(1, 3)
    j_tc = bm.solve(system, task, cost="torque_change", **opts).objective
    j_mj = bm.solve(system, task, cost="min_jerk", **opts).objective
    mix = bm.solve(
        system, task, cost={"torque_change": (1 - WEIGHT) / j_tc, "min_jerk": WEIGHT / j_mj}, **opts
    )
    print(
        f"w = {WEIGHT} (whole movement), N = {args.nodes}, {args.trials} trials per run, "
        f"grid of {args.resolution} steps"
    )
    print(
        f"{'sensors':<8} {'cutoff':>6} {'seed':>4} {'found':>6} {'expected':>8} "
        f"{'ci95':>15} {'fit error':>9} {'time':>6}"
    )
    found: dict[tuple[str, float], list[float]] = {}
    for sensors, cutoff in (("silent", 7.5), ("noisy", 7.5), ("noisy", 5.0)):
        for seed in range(args.seeds if sensors == "noisy" else 1):
            noise = NoiseModel(**HELD, **(SILENT if sensors == "silent" else {}))
            folder = Path(tempfile.mkdtemp())
            simulate_trials(
                mix, folder, trials=args.trials, seed=seed, noise=noise, kinematics="pose"
            )
            trials = analyze(
                load_trials(folder / "*.csv"),
                motion="1-3",
                options=AnalysisOptions(cutoff_hz=cutoff),
            ).trials
            started = time.perf_counter()
            result = bm.identify(
                system,
                trials,
                terms=["torque_change", "min_jerk"],
                resolution=args.resolution,
                bootstrap=200,
                **opts,
            )
            ratios = [
                WEIGHT / (1 - WEIGHT) * (s["min_jerk"] / j_mj) / (s["torque_change"] / j_tc)
                for s in result.scales
            ]
            expected = statistics.mean(r / (1 + r) for r in ratios)
            w = result.weights["min_jerk"]
            low, high = result.ci95["min_jerk"]
            found.setdefault((sensors, cutoff), []).append(w - expected)
            print(
                f"{sensors:<8} {cutoff:>6.1f} {seed:>4} {w:>6.3f} {expected:>8.3f} "
                f"[{low:.3f}, {high:.3f}] {result.fit_error:>9.5f} "
                f"{time.perf_counter() - started:>5.1f}s",
                flush=True,
            )
    for (sensors, cutoff), errors in found.items():
        spread = statistics.stdev(errors) if len(errors) > 1 else 0.0
        print(
            f"{sensors} sensors, cutoff {cutoff} Hz: found - expected = "
            f"{statistics.mean(errors):+.3f} on average, SD {spread:.3f} over {len(errors)} runs"
        )


if __name__ == "__main__":
    main()
