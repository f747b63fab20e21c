"""Time to analyse a whole experiment session: 4 subjects x 12 motions x 10 trials (480 trials).

Each trial is written as a real recording would be: 200 Hz, 2-3 s long (rest, a movement of
0.8-1.2 s between two targets on an arc of about 0.5 m radius, rest), encoder angles of the
shipped manipulandum quantised to 14 bits, and the readings of both 6-axis sensors with noise.
The trials are made without solving the model (arcs with minimum-jerk timing), so the benchmark
times only the session pipeline. It reports, as the median of ``--repeats`` runs:

- ``load``: `load_session` (reading every CSV, forward kinematics, motion detection);
- ``analyze``: `analyze` of the session (filtering, kinematics, onset/offset, curvature, forces,
  grouping into 48 groups, Table 1);
- ``save``: writing the tables, summary.json and the 36 figures.

The issue's target is load + analyze under 30 s on the 2-core machine.

    python benchmarks/session.py [--trials 10] [--repeats 1]
"""

from __future__ import annotations

import argparse
import math
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from bimanual.experiment import Manipulandum, analyze, load_session
from bimanual.task import target_set

RATE = 200.0


def write_session(root: Path, subjects: int, trials: int, seed: int = 0) -> int:
    rng = np.random.default_rng(seed)
    manipulandum = Manipulandum()
    targets = target_set()["targets"]
    motions = [(a, b) for a in targets for b in targets if a != b]
    count = 0
    for s in range(subjects):
        folder = root / f"S{s + 1}"
        folder.mkdir(parents=True)
        for a, b in motions:
            start, goal = np.array(targets[a]), np.array(targets[b])
            chord = goal[:2] - start[:2]
            left = np.array([-chord[1], chord[0]]) / np.linalg.norm(chord)
            # the subject's path over its progress 0..1 (about 0.5 m radius), in encoder angles
            progress = np.linspace(0.0, 1.0, 401)
            bow = 0.01 * (1 + 0.2 * s) * 4 * progress * (1 - progress)
            xy = start[:2] + progress[:, None] * chord + bow[:, None] * left
            path = manipulandum.encoders(np.column_stack([xy, np.zeros_like(progress)]))
            for k in range(trials):
                duration = rng.uniform(0.8, 1.2)
                rest = rng.uniform(0.6, 0.9)
                t = np.arange(0.0, duration + 2 * rest, 1 / RATE)  # 2.0-3.0 s
                sv = np.clip((t - rest) / duration, 0, 1)
                shape = 10 * sv**3 - 15 * sv**4 + 6 * sv**5
                encoders = np.column_stack([np.interp(shape, progress, q) for q in path.T])
                step = 2 * math.pi / 2**14
                encoders = np.round(encoders / step) * step
                fint = 10 + 2 * np.sin(math.pi * sv)
                sensors = []
                for sign in (1, -1):
                    sensors += [fint / 2, sign * 0.1 * np.ones_like(t), 4.165 * np.ones_like(t)]
                    sensors += [np.zeros_like(t)] * 3
                noise = rng.normal(0, 0.05, (len(t), 12))
                table = np.column_stack([t, encoders, np.column_stack(sensors) + noise])
                header = "t,q1,q2,q3," + ",".join(
                    f"{kind}{side}_{axis}"
                    for side in "lr"
                    for kind, axis in [("f", "x"), ("f", "y"), ("f", "z")]
                    + [("m", "x"), ("m", "y"), ("m", "z")]
                )
                np.savetxt(
                    folder / f"{a}-{b}_{k + 1:02d}.csv",
                    table,
                    delimiter=",",
                    header=header,
                    comments="",
                    fmt="%.8g",
                )
                count += 1
    return count


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--subjects", type=int, default=4)
    parser.add_argument("--trials", type=int, default=10, help="trials per subject and motion")
    parser.add_argument("--repeats", type=int, default=1)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        root = Path(folder) / "data"
        started = time.perf_counter()
        count = write_session(root, args.subjects, args.trials)
        print(f"wrote {count} trials in {time.perf_counter() - started:.1f} s")
        times: dict[str, list[float]] = {"load": [], "analyze": [], "save": []}
        for repeat in range(args.repeats):
            started = time.perf_counter()
            session = load_session(root)
            times["load"].append(time.perf_counter() - started)
            started = time.perf_counter()
            result = analyze(session)
            _ = result.table1, result.by_motion_table
            times["analyze"].append(time.perf_counter() - started)
            started = time.perf_counter()
            result.save(Path(folder) / f"out{repeat}")
            times["save"].append(time.perf_counter() - started)
        median = {k: statistics.median(v) for k, v in times.items()}
        print(
            f"{len(result.trials)} trials analysed in {len(result.groups)} groups, "
            f"{len(result.rejected)} rejected"
        )
        for key, value in median.items():
            print(f"{key:<8} {value:6.2f} s")
        total = median["load"] + median["analyze"]
        print(
            f"load + analyze {total:.2f} s ({1000 * total / count:.1f} ms per trial; target 30 s)"
        )
        print(f"with save (what bimanual analyze does) {total + median['save']:.2f} s")


if __name__ == "__main__":
    main()
