"""Wall and processor time of ``bimanual solve 1-3`` as a user runs it, and what it imports.

Each run is a process of its own (``python -m bimanual.cli solve 1-3 --out TMP``), with its
figures and motion.html and with ``--no-figures``: the median wall time over the repeats and
the median processor time (user + system, of the command and the processes it waited for:
the figure process and its forked copy), with the load average of the machine. The NLP's
compiled library should be in the cache already (run the command once: the first run compiles
it); the number of the command is the warm one.

A warning is printed when the runs would compile the package from source each time
(``PYTHONDONTWRITEBYTECODE`` set and no bytecode cache): their times are then not a user's.

Then ``python -X importtime``: the largest cumulative entries of ``import bimanual.cli`` (the
parsers of every command: no solver, no plotting library) and the top-level imports of the
solve itself (each imported module with what it imported).

    python benchmarks/command.py [--repeats 7] [--top 12]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SOLVE = [sys.executable, "-m", "bimanual.cli", "solve", "1-3"]


def timed(command: list[str]) -> tuple[float, float]:
    """Wall and processor seconds of one run of ``command`` (its children included)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed ({done.returncode}): {done.stderr[-2000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def command_times(extra: list[str], repeats: int, folder: Path) -> tuple[float, float]:
    """Median wall and processor seconds of ``bimanual solve 1-3 EXTRA`` over ``repeats``."""
    runs = [timed([*SOLVE, "--out", str(folder / "run"), *extra]) for _ in range(repeats)]
    return statistics.median(w for w, _ in runs), statistics.median(c for _, c in runs)


def import_times(command: list[str], top_level_only: bool) -> list[tuple[float, str]]:
    """``(cumulative seconds, module)`` of ``python -X importtime`` for ``command``."""
    done = subprocess.run(
        [sys.executable, "-X", "importtime", *command], capture_output=True, text=True
    )
    entries = []
    for line in done.stderr.splitlines():
        if not line.startswith("import time:") or "cumulative" in line:
            continue
        _, cumulative, name = line[len("import time:") :].split("|")
        if top_level_only and name.startswith("  "):
            continue
        entries.append((int(cumulative) / 1e6, name.strip()))
    return sorted(entries, reverse=True)


def bytecode_warning() -> str | None:
    """Why the times would not be a user's: the package's modules have no bytecode cache and
    ``PYTHONDONTWRITEBYTECODE`` keeps every run from writing one, so that each run compiles
    them all from source (about 0.1 s of every run; ``pip install .`` writes the caches)."""
    import importlib.util

    import bimanual.cli

    cached = Path(importlib.util.cache_from_source(bimanual.cli.__file__)).is_file()
    if cached or not os.environ.get("PYTHONDONTWRITEBYTECODE"):
        return None
    return (
        "warning: PYTHONDONTWRITEBYTECODE is set and bimanual has no bytecode cache: every run "
        "compiles its modules from source (unset it for one run to write the caches)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--top", type=int, default=12)
    args = parser.parse_args()
    os.environ.setdefault("BIMANUAL_BACKGROUND_COMPILE", "0")
    with tempfile.TemporaryDirectory(prefix="bimanual-command-") as name:
        folder = Path(name)
        timed([*SOLVE, "--out", str(folder / "run")])  # compiles the library if it is missing
        warning = bytecode_warning()
        if warning:
            print(warning)
        print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
        for label, extra in (("with its figures", []), ("--no-figures", ["--no-figures"])):
            wall, cpu = command_times(extra, args.repeats, folder)
            print(f"bimanual solve 1-3 {label:<17} wall {wall:.3f} s  cpu {cpu:.3f} s (medians)")
        print("\nimport bimanual.cli (cumulative import time):")
        for seconds, module in import_times(["-c", "import bimanual.cli"], False)[: args.top]:
            print(f"  {seconds:7.3f} s  {module}")
        print("\nbimanual solve 1-3: the top-level imports (cumulative):")
        solve = ["-m", "bimanual.cli", "solve", "1-3", "--out", str(folder / "run")]
        for seconds, module in import_times(solve, True)[: args.top]:
            print(f"  {seconds:7.3f} s  {module}")
        print(f"\nload average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
