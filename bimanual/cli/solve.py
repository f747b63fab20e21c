"""``bimanual solve``: predict a movement (planar, or in 3-D with ``--robot``) and write its files."""

from __future__ import annotations

import argparse
import contextlib
import importlib
import threading
from pathlib import Path
from typing import Any

from ..figure_data import figure_data
from ..figure_worker import FigureProcess
from ..json_text import jsonable
from ..output import check_output_dir, check_output_file
from .arguments import (
    add_command,
    add_json_option,
    add_system_options,
    add_task_options,
    progress_solve,
    robot_system_from_args,
    system_from_args,
    task_from_args,
)
from .report import EXIT_OK, EXIT_PROBLEM, number, report, say, write_json, write_result
from .target_options import targets_from_args, write_target_record


def cmd_solve(args: argparse.Namespace) -> int:
    """Predict a movement with the optimal control model and write its files."""
    # the set the motion names targets of and the path figure draws (None: the shipped one)
    targets = targets_from_args(args) if args.motion else None
    task = task_from_args(args, targets)
    out = check_output_dir(
        args.out if args.out is not None else Path("results") / task.name, command=args.command
    )
    json_path = check_output_file(args.json)
    robots = robot_system_from_args(args)
    # a planar solve's figures: a process started now, ready to draw them once solved
    figures = FigureProcess.start() if robots is None and not args.no_figures else None
    try:
        system = robots if robots is not None else system_from_args(args)
        if robots is not None:
            _prefetch("scipy.integrate")  # the 3-D checks re-integrate with it
        solution = progress_solve(system, task, args)
        out = write_result(
            out,
            solution.status == "solved",
            lambda folder: _write(solution, folder, args.no_figures, figures, targets),
            command=args.command,
        )
    finally:
        if figures is not None:
            figures.stop()
    summary = jsonable(solution.summary())
    table = _summary_table(summary) if robots is None else _checks_table(summary)
    return _finish_solve(args, solution, summary, table, out, json_path)


def _prefetch(module: str) -> threading.Thread:
    """Import ``module`` in a thread of its own while the command solves: CasADi releases the
    GIL while it evaluates and the solver iterates, so on a second core the import (SciPy's
    ``integrate``, which the 3-D checks use: about 0.4 s) is done by the time they need it. A
    failure is left to the import that needs the module. A daemon: a Ctrl-C that interrupts the
    command's own import can leave a module lock that this thread then waits for forever, and
    the process must not wait for it at exit."""

    def load() -> None:
        with contextlib.suppress(Exception):
            importlib.import_module(module)

    thread = threading.Thread(target=load, name=f"import {module}", daemon=True)
    thread.start()
    return thread


def _write(
    solution, folder: Path, no_figures: bool, figures: FigureProcess | None, targets=None
) -> None:
    """The solution's files and ``targets.json``, then (unless ``no_figures``) its figures and
    ``motion.html``: a planar solution's figures drawn by ``figures`` meanwhile, a 3-D one's
    here; the path figure draws ``targets`` (`bimanual.targets.TargetSet`, or None: the shipped
    set), which ``targets.json`` records (`bm.plot(..., targets=DIR / "targets.json")`)."""
    solution.write_into(folder)
    write_target_record(folder, targets)
    if no_figures:
        return
    from ..replays import write_replay

    if figures is None:
        from ..figures import close, plot

        close(plot(solution, folder, targets=targets))
        write_replay(solution, folder / "motion.html")
        return
    try:
        figures.draw(figure_data(solution, targets), folder)
        write_replay(solution, folder / "motion.html")
        figures.wait()
    except BaseException:  # stopped before the unfinished folder is removed
        figures.stop()
        raise


def _checks_table(summary: dict[str, Any]) -> str:
    """The 3-D summary: status, objective and every check's value."""
    rows = [("status", summary["status"]), ("objective", f"{summary['objective']:.6g}")]
    rows += [(c["name"], f"{c['value']:.3g}") for c in summary["checks"].values()]
    return _aligned(rows)


def _summary_table(summary: dict[str, Any]) -> str:
    deviation = summary["path_deviation_max_m"]
    rows = [
        ("status", summary["status"]),
        ("objective", number(summary["objective"], ".6g")),
        ("iterations", summary["iterations"]),
        ("solve time", f"{summary['solve_time_s']:.3f} s"),
        ("dynamics residual", number(summary["max_dynamics_residual"], ".2e")),
        ("boundary error", number(summary["max_boundary_error"], ".2e")),
        ("min friction margin", f"{number(summary['min_friction_margin_N'], '.3f')} N"),
        ("peak speed", f"{number(summary['peak_speed_mps'], '.3f')} m/s"),
        ("normalised peak velocity", number(summary["normalized_peak_velocity"], ".3f")),
        ("path deviation", f"{number(None if deviation is None else 1000 * deviation, '.2f')} mm"),
        (
            "radius of curvature",
            "straight"
            if summary["radius_of_curvature_m"] is None
            else f"{summary['radius_of_curvature_m']:+.3f} m",
        ),
        (
            "fint start/min/max/end",
            " / ".join(number(summary["fint_N"][k], ".2f") for k in ("start", "min", "max", "end"))
            + " N",
        ),
    ]
    return _aligned(rows)


def _aligned(rows: list[tuple[str, str]]) -> str:
    """``name  value`` lines, the values in one column."""
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)


def _finish_solve(
    args: argparse.Namespace, solution, summary: dict, table: str, out: Path, json_path
) -> int:
    """Print the summary table, write the JSON ``summary``, and exit 3 unless solved."""
    report(args, table)
    report(args, f"files in {out}/")
    write_json(json_path, summary)
    if solution.status != "solved":
        say(f"bimanual: {solution.status}: {solution.message}")
        return EXIT_PROBLEM
    return EXIT_OK


def add_parser(subparsers) -> argparse.ArgumentParser:
    solve = add_command(
        subparsers, "solve", cmd_solve, "predict a movement with the minimum torque-change model"
    )
    add_task_options(solve)
    add_system_options(solve)
    solve.add_argument("--out", metavar="DIR", help="output folder (default results/<motion>)")
    solve.add_argument(
        "--no-figures",
        action="store_true",
        help="data files only: no figures, no motion.html replay (in Python, "
        "bm.plot(bm.load_solution(DIR), DIR, targets=DIR / 'targets.json') draws the figures, "
        ".animate(FILE) the replay)",
    )
    add_json_option(solve)
    return solve
