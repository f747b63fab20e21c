"""Wall time of the default scorecard: every model of ``models/scorecard.toml`` over the
twelve motions and the heavy-handle pair (16 solves a model), N = 50, 2 Dask workers.

The time includes the local cluster's start and each worker's build of the NLPs it meets (one
per cost). Models whose option or cost this build does not have are refused at once and cost
nothing. Target: under 5 minutes on the 2-core machine.

Measured (branch score, the grip options, ``commanded_torque_change`` and ``object_damping`` not
wired yet: 8 models solved, 2 refused, 128 solves, uncompiled, cold NLP cache of no library):
331.8 s, with the two cores shared with other work (load average about 6) — over the target
under that load; not measured on an idle machine.

The heavy handle's free-grip jobs start from the light handle's (`bimanual.scorecards.run`)
unless ``--no-warm-start``; the script prints the solves by how they started.

    python benchmarks/scorecard.py [--workers 2] [--nodes 50] [--out DIR] [--no-warm-start]
"""

from __future__ import annotations

import argparse
import time
from collections import Counter


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--nodes", type=int, default=50)
    parser.add_argument("--out", default=None, help="also write the scorecard's folder")
    parser.add_argument("--no-warm-start", action="store_true")
    args = parser.parse_args()

    import bimanual as bm

    started = time.perf_counter()
    card = bm.scorecard(
        None,
        nodes=args.nodes,
        workers=args.workers,
        out=args.out,
        warm_start=not args.no_warm_start,
    )
    elapsed = time.perf_counter() - started
    statuses = Counter(state["status"] for state in card.statuses.values())
    solves = Counter(row.get("status") for row in card.metrics)
    print(f"models: {len(card.variants)} ({dict(statuses)}); solves: {dict(solves)}")
    for name, count in card.holds_count().items():
        print(f"  {name:<14} {count:>2} findings hold")
    for started in (False, True):
        rows = [
            r for r in card.metrics if "iterations" in r and bool(r["warm_start_from"]) == started
        ]
        print(
            f"  {'warm-started' if started else 'cold'}: {len(rows)} solves, "
            f"{sum(r['iterations'] for r in rows)} iterations"
        )
    print(f"scorecard: {elapsed:.1f} s wall with {args.workers} workers, N = {args.nodes}")


if __name__ == "__main__":
    main()
