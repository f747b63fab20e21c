"""The ``bimanual`` command line.

Exit status: 0 on success, 2 for bad input (one line naming the input), 3 when the problem is
infeasible or a solver fails (one line naming the solver status and the binding constraint),
130 when interrupted (Ctrl-C). Output paths are checked before any work starts, and results are
written atomically (`bimanual.output`): a failure or a Ctrl-C leaves earlier results as they were.
"""

from __future__ import annotations

import argparse
import importlib
import json
import logging
import math
import os
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from . import __version__
from .choices import HESSIANS, KINEMATICS, OBJECTIVES, SOLVERS
from .errors import InputError, ProblemError
from .output import (
    check_output_dir,
    check_output_file,
    json_text,
    jsonable,
    replace_dir,
    write_files,
    write_text,
)

EXIT_OK, EXIT_INPUT, EXIT_PROBLEM, EXIT_INTERRUPTED = 0, 2, 3, 130


class _Parser(argparse.ArgumentParser):
    """argparse whose usage errors exit with status 2 and one line, as every input error."""

    def error(self, message: str) -> None:  # noqa: D401
        self.exit(EXIT_INPUT, f"bimanual: error: {message}\n")


def _say(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def _float_list(text: str, count: tuple[int, ...], name: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise InputError(f"{name} must be comma-separated numbers, got {text!r}") from None
    if len(values) not in count or not all(math.isfinite(v) for v in values):
        raise InputError(
            f"{name} needs {' or '.join(map(str, count))} finite numbers, got {text!r}"
        )
    return values


def _end_values(text: str, name: str) -> list[float | None]:
    """``V``, ``START,END`` or ``free`` in place of either: numbers, ``None`` where free."""
    parts = [part.strip() for part in text.split(",")]
    if len(parts) not in (1, 2):
        raise InputError(f"{name} needs 1 or 2 values (START,END: numbers or free), got {text!r}")
    values: list[float | None] = []
    for part in parts:
        if part.lower() == "free":
            values.append(None)
            continue
        try:
            value = float(part)
        except ValueError:
            raise InputError(
                f"{name} must be comma-separated numbers or free, got {text!r}"
            ) from None
        if not math.isfinite(value):
            raise InputError(f"{name} values must be finite numbers or free, got {text!r}")
        values.append(value)
    return values


# -- shared options ----------------------------------------------------------------------------


def _add_system_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("system")
    group.add_argument(
        "--system",
        metavar="FILE",
        help="system.json (arms, object, mu); default: the shipped system",
    )
    group.add_argument(
        "--subject", metavar="FILE", help="subject TOML: arms made from its anthropometrics"
    )
    group.add_argument("--mass", type=float, help="handle mass [kg] (inertia scales with it)")
    group.add_argument("--mu", type=float, help="friction coefficient palm-handle")
    group.add_argument(
        "--robot",
        metavar="NAME[,NAME]",
        help="arms in 3-D from example-robot-data: baxter, human, or panda,panda (see "
        "bimanual.robots)",
    )
    group.add_argument(
        "--bases",
        metavar="X,Y,Z,YAW;X,Y,Z,YAW",
        help="with --robot of single arms: the left and right base placements [m, rad] "
        "(write --bases=... when the first number is negative)",
    )
    group.add_argument(
        "--object-motion",
        choices=("plane", "se3"),
        help="with --robot: the handle in the horizontal plane (default, held level by the "
        "palms) or free in SE(3), lifting and tilting (bimanual.spatial.motion)",
    )


def _robot_system_from_args(args: argparse.Namespace):
    """The 3-D system of --robot and --bases (None without --robot)."""
    if not getattr(args, "robot", None):
        for option in ("bases", "object_motion"):
            if getattr(args, option, None):
                raise InputError(f"--{option.replace('_', '-')} needs --robot")
        return None
    if args.system:
        raise InputError("give --robot or --system, not both")
    from .spatial.system import SpatialSystem

    names = [n.strip() for n in args.robot.split(",")]
    if len(names) not in (1, 2) or not all(names):
        raise InputError(f"--robot must be NAME or LEFT,RIGHT, got {args.robot!r}")
    bases = None
    if args.bases:
        parts = args.bases.split(";")
        if len(parts) != 2:
            raise InputError(f"--bases must be X,Y,Z,YAW;X,Y,Z,YAW, got {args.bases!r}")
        bases = [_float_list(part, (4,), "--bases") for part in parts]
    kwargs: dict[str, Any] = {}
    if args.subject:  # resizes the human model (an InputError for other robots)
        kwargs["subject"] = args.subject
    if getattr(args, "mu", None) is not None:
        kwargs["mu"] = args.mu
    if getattr(args, "object_motion", None):
        kwargs["object_motion"] = args.object_motion
    if getattr(args, "mass", None) is not None:
        from .handle import Handle

        if not (math.isfinite(args.mass) and args.mass > 0):
            raise InputError(f"--mass must be a positive number of kg, got {args.mass}")
        kwargs["handle"] = Handle.named("light").with_mass(args.mass)
    return SpatialSystem.from_robots(names[0], names[-1], bases=bases, **kwargs)


def _system_from_args(args: argparse.Namespace):
    from .system import BimanualSystem

    if args.system and args.subject:
        raise InputError("give --system or --subject, not both")
    if args.system:
        system = BimanualSystem.from_json(args.system)
    elif args.subject:
        system = BimanualSystem.from_subject(args.subject)
    else:
        system = BimanualSystem.default()
    changes: dict[str, Any] = {}
    if getattr(args, "mass", None) is not None:
        if not (math.isfinite(args.mass) and args.mass > 0):
            raise InputError(f"--mass must be a positive number of kg, got {args.mass}")
        changes["handle"] = system.handle.with_mass(args.mass)
    if getattr(args, "mu", None) is not None:
        changes["mu"] = args.mu
    return system.replace(**changes) if changes else system


def _add_task_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("motion", nargs="?", help="START-GOAL between targets 1-4, e.g. 1-3")
    group = parser.add_argument_group("task")
    group.add_argument("--start", metavar="X,Y,PHI", help="start pose instead of a target")
    group.add_argument("--goal", metavar="X,Y,PHI", help="goal pose instead of a target")
    group.add_argument("--duration", type=float, help="movement time [s] (default 1.0)")
    group.add_argument(
        "--fint",
        metavar="START[,END]",
        help="interaction force at the ends [N] (default 10); 'free' lets the model choose it, "
        "at both ends (free) or one (free,END or START,free)",
    )
    for end in ("start", "goal"):
        group.add_argument(
            f"--{end}-velocity",
            metavar="VX,VY,VPHI",
            help=f"object velocity at the {end} [m/s, m/s, rad/s] (default rest)",
        )
        group.add_argument(
            f"--{end}-acceleration",
            metavar="AX,AY,APHI",
            help=f"object acceleration at the {end} [m/s^2, m/s^2, rad/s^2] (default 0); "
            f"write --{end}-acceleration=-0.3,0,0 when it starts with a minus sign",
        )
    group = parser.add_argument_group("optimal control")
    group.add_argument("--nodes", type=int, default=100, help="shooting intervals N (default 100)")
    group.add_argument(
        "--cost",
        default="torque_change",
        help="cost, e.g. torque_change, min_jerk, torque, fint_change, or torque_change+0.1*min_jerk",
    )
    group.add_argument("--solver", default="ipopt", choices=SOLVERS)
    group.add_argument("--hessian", default="gauss-newton", choices=HESSIANS)
    group.add_argument("--no-compile", action="store_true", help="do not compile the NLP to C")
    group.add_argument(
        "--fn-min", type=float, default=0.0, help="lower bound of each palm normal force [N]"
    )
    group.add_argument(
        "--no-cop-limit", action="store_true", help="let the centre of pressure leave the palm"
    )
    group.add_argument("--torque-limit", type=float, help="bound on every joint torque [N m]")


def _task_from_args(args: argparse.Namespace):
    from .task import Task

    extra: dict[str, Any] = {}
    if args.duration is not None:
        extra["duration"] = args.duration
    if args.fint is not None:
        values = _end_values(args.fint, "--fint")
        extra["fint"] = (values[0], values[-1])
    for end in ("start", "goal"):
        for kind in ("velocity", "acceleration"):
            text = getattr(args, f"{end}_{kind}", None)
            if text is not None:
                extra[f"{end}_{kind}"] = _float_list(text, (3,), f"--{end}-{kind}")
    if args.start or args.goal:
        if args.motion:
            raise InputError("give a motion START-GOAL or --start/--goal, not both")
        if not (args.start and args.goal):
            raise InputError("--start and --goal go together")
        start = _float_list(args.start, (3,), "--start")
        goal = _float_list(args.goal, (3,), "--goal")
        return Task(start=start, goal=goal, name="custom", **extra)
    if not args.motion:
        raise InputError("a motion (e.g. 1-3) or --start and --goal is required")
    return Task.parse_motion(args.motion, **extra)


def _ocp_values(args: argparse.Namespace) -> dict[str, Any]:
    return {
        "nodes": args.nodes,
        "solver": args.solver,
        "hessian": args.hessian,
        "compile": False if args.no_compile else "auto",
        "fn_min": args.fn_min,
        "cop_limit": not args.no_cop_limit,
        "torque_limit": args.torque_limit,
    }


def _write_json(path: str | Path | None, data: dict[str, Any]) -> None:
    """The summary as JSON to ``path`` (``-``: standard output), NaN written as null."""
    if not path:
        return
    text = json_text(data)
    if str(path) == "-":
        sys.stdout.write(text)
        sys.stdout.flush()
    else:
        write_text(path, text)


def _report(args: argparse.Namespace, text: str) -> None:
    """Human-readable output: standard output, or standard error when ``--json -`` owns stdout."""
    if getattr(args, "json", None) == "-":
        _say(text)
    else:
        print(text)


# -- sub-commands ------------------------------------------------------------------------------


def cmd_inspect(args: argparse.Namespace) -> int:
    """Print the system; with --out write system.json and the URDF copies."""
    from .inspection import describe_system

    if args.out:
        check_output_dir(args.out)
    robots = _robot_system_from_args(args)
    if robots is not None:
        from .spatial.inspection import describe_spatial_system

        print(describe_spatial_system(robots))
        if args.out:
            with replace_dir(args.out) as folder:
                (Path(folder) / "system.json").write_text(
                    json.dumps(jsonable(robots.describe()), indent=2) + "\n"
                )
            print(f"\nwrote {Path(args.out) / 'system.json'}")
        return EXIT_OK
    system = _system_from_args(args)
    print(describe_system(system))
    if args.out:
        with replace_dir(args.out) as folder:
            system.save(folder)
        print(f"\nwrote {Path(args.out) / 'system.json'} and the URDF files next to it")
    return EXIT_OK


def cmd_urdf(args: argparse.Namespace) -> int:
    """Write the left and right arm URDFs of a subject."""
    from .anthropometry import Subject
    from .urdf_writer import write_arm_urdfs

    check_output_dir(args.out, replace=False)
    if args.subject:
        subject = Subject.from_toml(args.subject)
    else:
        if args.height is None or args.mass is None:
            raise InputError("give --height and --mass, or --subject FILE")
        subject = Subject(height_m=args.height, mass_kg=args.mass, sex=args.sex, name=args.name)
    with tempfile.TemporaryDirectory(prefix="bimanual-urdf-") as build:
        built = write_arm_urdfs(subject, build)
        files = {path.name: path.read_text() for path in built.values()}
    write_files(args.out, files)  # both or neither, never over a folder of someone else's
    paths = {side: Path(args.out) / path.name for side, path in built.items()}
    for side, path in paths.items():
        print(f"{side}: {path}")
    return EXIT_OK


def _import_in_background(module: str) -> threading.Thread:
    """Import ``module`` in a thread while the caller goes on (join it before use).

    The solver releases the GIL while it iterates, so matplotlib (some 0.4 s to import)
    is imported during the solve on a second core. A failed import is left to the caller's
    own import, which raises it where it belongs.
    """

    def run() -> None:
        try:
            importlib.import_module(module)
        except Exception:  # noqa: BLE001 - the main thread's import reports it
            pass

    thread = threading.Thread(target=run, name=f"import {module}", daemon=True)
    thread.start()
    return thread


def _progress_solve(system, task, args: argparse.Namespace, **extra):
    """Solve with a progress line per stage on stderr."""
    from .ocp import solve

    _say(f"solving {task.name} ({args.cost}, N = {args.nodes}, {args.solver}) ...")
    started = time.perf_counter()
    solution = solve(system, task, cost=args.cost, **_ocp_values(args), **extra)
    _say(
        f"  build {solution.build_time:.2f} s, solve {solution.solve_time:.2f} s, "
        f"{solution.iterations} iterations, total {time.perf_counter() - started:.2f} s"
    )
    return solution


def _summary_table(summary: dict[str, Any]) -> str:
    deviation = summary["path_deviation_max_m"]
    rows = [
        ("status", summary["status"]),
        ("objective", _number(summary["objective"], ".6g")),
        ("iterations", summary["iterations"]),
        ("solve time", f"{summary['solve_time_s']:.3f} s"),
        ("dynamics residual", _number(summary["max_dynamics_residual"], ".2e")),
        ("boundary error", _number(summary["max_boundary_error"], ".2e")),
        ("min friction margin", f"{_number(summary['min_friction_margin_N'], '.3f')} N"),
        ("peak speed", f"{_number(summary['peak_speed_mps'], '.3f')} m/s"),
        ("normalised peak velocity", _number(summary["normalized_peak_velocity"], ".3f")),
        ("path deviation", f"{_number(None if deviation is None else 1000 * deviation, '.2f')} mm"),
        (
            "radius of curvature",
            "straight"
            if summary["radius_of_curvature_m"] is None
            else f"{summary['radius_of_curvature_m']:+.3f} m",
        ),
        (
            "fint start/min/max/end",
            " / ".join(_number(summary["fint_N"][k], ".2f") for k in ("start", "min", "max", "end"))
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
    _report(args, table)
    _report(args, f"files in {out}/")
    _write_json(json_path, summary)
    if solution.status != "solved":
        _say(f"bimanual: {solution.status}: {solution.message}")
        return EXIT_PROBLEM
    return EXIT_OK


def cmd_solve(args: argparse.Namespace) -> int:
    """Predict a movement with the optimal control model and write its files."""
    task = _task_from_args(args)
    out = check_output_dir(args.out or Path("results") / task.name)
    json_path = check_output_file(args.json)
    robots = _robot_system_from_args(args)
    if robots is not None:
        return _solve_spatial(robots, task, args, out, json_path)
    system = _system_from_args(args)
    plotting = None if args.no_figures else _import_in_background("bimanual.plots")
    solution = _progress_solve(system, task, args)
    with replace_dir(out) as folder:
        solution.write_into(folder, figures=False)
        if plotting is not None:
            plotting.join()
            from .plots import save_solution_figures

            save_solution_figures(solution, folder)
    summary = jsonable(solution.summary())
    return _finish_solve(args, solution, summary, _summary_table(summary), out, json_path)


def _solve_spatial(system, task, args: argparse.Namespace, out: Path, json_path) -> int:
    """``solve --robot``: the full-coordinate problem of `bimanual.spatial`."""
    from .spatial.ocp import SpatialOptions
    from .spatial.ocp import solve as solve_spatial

    if args.cost not in ("torque_change", "min_torque_change"):
        raise InputError(f"--robot supports --cost torque_change only, got {args.cost!r}")
    _say(f"solving {task.name} in 3-D ({args.robot}, N = {args.nodes}) ...")
    started = time.perf_counter()
    solution = solve_spatial(system, task, options=SpatialOptions(nodes=args.nodes))
    _say(
        f"  build {solution.build_time:.2f} s, solve {solution.solve_time:.2f} s, "
        f"{solution.iterations} iterations, total {time.perf_counter() - started:.2f} s"
    )
    with replace_dir(out) as folder:
        solution.save(folder)
        if not args.no_figures:
            from .spatial.plots import save_spatial_figures

            save_spatial_figures(solution, folder)
    summary = jsonable(solution.summary())
    rows = [("status", summary["status"]), ("objective", f"{summary['objective']:.6g}")]
    rows += [(c["name"], f"{c['value']:.3g}") for c in summary["checks"].values()]
    return _finish_solve(args, solution, summary, _aligned(rows), out, json_path)


def _add_json_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--json", metavar="FILE", help="also write the summary as JSON to FILE (- for stdout)"
    )


def _add_distribution_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("per-instant QPs")
    group.add_argument("--objective", default="min_torque", choices=OBJECTIVES)
    group.add_argument(
        "--facets", type=int, default=16, help="facets of each friction polyhedron (default 16)"
    )
    group.add_argument(
        "--fint-weight", type=float, default=0.01, help="weight of fint^2 in min_torque_fint"
    )


def _distribution_values(args: argparse.Namespace) -> dict[str, Any]:
    return {"objective": args.objective, "facets": args.facets, "fint_weight": args.fint_weight}


def _number(value: float | None, spec: str) -> str:
    """``value`` formatted, or ``-`` where there is none (no instant solved, say)."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return format(value, spec)


def _report_infeasible(distribution) -> int:
    """Exit 0 if every instant is solved; else say which instants failed and why, exit 3."""
    bad = distribution.infeasible_instants
    if not bad:
        return EXIT_OK
    total = len(distribution.t)
    friction = [item for item in bad if item["cause"] == "friction"]
    if friction:
        worst = max(friction, key=lambda item: item["missing_margin_N"])
        _say(
            f"bimanual: friction constraint: {len(friction)} of {total} instants infeasible "
            f"(first at t = {friction[0]['t']:.3f} s; largest missing margin "
            f"{worst['missing_margin_N']:.3g} N at t = {worst['t']:.3f} s)"
        )
    for cause in sorted({item["cause"] for item in bad} - {"friction"}):
        times = [item["t"] for item in bad if item["cause"] == cause]
        _say(
            f"bimanual: {len(times)} of {total} instants not solved: {cause} "
            f"(first at t = {times[0]:.3f} s)"
        )
    return EXIT_PROBLEM


def _is_spatial_result(result_dir: str | Path) -> bool:
    """Whether ``result_dir`` holds a 3-D solve (its ``system.json`` says ``kind: spatial``)."""
    path = Path(result_dir) / "system.json"
    try:
        return json.loads(path.read_text()).get("kind") == "spatial"
    except (OSError, ValueError, AttributeError):
        return False  # the planar loader says what is wrong with the folder


def _distribute_spatial(args: argparse.Namespace) -> int:
    """``distribute`` on a 3-D result folder: the least-torque palm wrenches per instant."""
    from .api import distribute
    from .spatial.solution import SpatialSolution

    if args.objective != "min_torque":
        raise InputError(f"3-D results: --objective min_torque only, got {args.objective!r}")
    solution = SpatialSolution.load(args.result_dir)
    if solution.status != "solved":
        raise InputError(
            f"{args.result_dir}: the solve there did not succeed (status {solution.status}); "
            "distribute needs a solved trajectory"
        )
    out = check_output_dir(args.out or args.result_dir, replace=False)
    json_path = check_output_file(args.json)
    distribution = distribute(solution.system, solution, fn_min=args.fn_min)
    distribution.save(out)
    summary = jsonable(distribution.summary())
    _report(
        args,
        f"{summary['qps']} QPs ({summary['objective']}, 3-D), {summary['infeasible']} "
        f"infeasible, {summary['failed']} failed, {summary['qps_per_s']:.0f} QPs/s, max "
        f"equality residual {_number(summary['max_equality_residual_N'], '.1e')} N, min cone "
        f"margin {_number(summary['min_cone_margin'], '.2e')}; files in {out}/",
    )
    _write_json(json_path, summary)
    return EXIT_OK if distribution.solved else EXIT_PROBLEM


def cmd_distribute(args: argparse.Namespace) -> int:
    """Per-instant force distribution on the trajectory of a solve."""
    from .api import distribute
    from .solution import Solution

    if _is_spatial_result(args.result_dir):
        return _distribute_spatial(args)
    solution = Solution.load(args.result_dir)
    if solution.status != "solved":
        raise InputError(
            f"{args.result_dir}: the solve there did not succeed (status {solution.status}"
            + (f": {solution.message}" if solution.message else "")
            + "); distribute needs a solved trajectory"
        )
    out = check_output_dir(args.out or args.result_dir, replace=False)
    json_path = check_output_file(args.json)
    distribution = distribute(
        solution.system, solution, fn_min=args.fn_min, **_distribution_values(args)
    )
    distribution.save(out)
    summary = jsonable(distribution.summary())
    _report(
        args,
        f"{summary['qps']} QPs ({summary['objective']}), {summary['infeasible']} infeasible, "
        f"{summary['qps_per_s']:.0f} QPs/s "
        f"({summary['proxsuite_iterations']['mean']:.1f} ProxSuite iterations per QP), "
        f"max equality residual {summary['max_equality_residual_N']:.1e} N, "
        f"min friction margin {_number(summary['min_friction_margin_N'], '.3f')} N; "
        f"files in {out}/",
    )
    _write_json(json_path, summary)
    return _report_infeasible(distribution)


def cmd_compare(args: argparse.Namespace) -> int:
    """Global optimal control against local QPs on the same trajectory."""
    from .api import compare

    task = _task_from_args(args)
    out = check_output_dir(args.out or Path("results") / f"compare-{task.name}")
    json_path = check_output_file(args.json)
    robots = _robot_system_from_args(args)
    if robots is not None:
        if args.objective != "min_torque" or args.cost not in (
            "torque_change",
            "min_torque_change",
        ):
            raise InputError(
                "--robot compares --cost torque_change with --objective min_torque only"
            )
        _say(f"solving {task.name} globally in 3-D ({args.robot}), then min_torque per instant ...")
        comparison = compare(
            robots, task, nodes=args.nodes, distribution_options={"fn_min": args.fn_min}
        )
    else:
        system = _system_from_args(args)
        _say(f"solving {task.name} globally, then {args.objective} per instant ...")
        comparison = compare(
            system,
            task,
            cost=args.cost,
            **_ocp_values(args),
            **{
                "distribution_options": {
                    k: v for k, v in _distribution_values(args).items() if k != "objective"
                }
                | {"fn_min": args.fn_min},
                "objective": args.objective,
            },
        )
    comparison.save(out)
    summary = jsonable(comparison.summary())
    for key in (
        "fint_rmse_N",
        "fint_max_abs_diff_N",
        "torque_change_cost_local",
        "torque_change_cost_global",
    ):
        _report(args, f"{key:<28} {_number(summary[key], '.4g')}")
    _report(args, f"files in {out}/")
    _write_json(json_path, summary)
    if comparison.global_solution.status != "solved":
        _say(f"bimanual: {comparison.global_solution.status}: {comparison.global_solution.message}")
        return EXIT_PROBLEM
    if robots is not None:
        return EXIT_OK if comparison.local.solved else EXIT_PROBLEM
    return _report_infeasible(comparison.local)


PRINTED_TRIAL_ROWS = 40  # a longer per-trial table is only written to trials.csv


def _text_table(rows: list[dict[str, Any]], columns: list[str] | None = None) -> str:
    """Rows as aligned text columns; numbers to 4 significant digits, ``None`` as ``-``."""
    if not rows:
        return "(none)"
    columns = columns or list(rows[0])

    def cell(value: Any) -> str:
        if value is None:
            return "-"
        if isinstance(value, float):
            return format(value, ".4g")
        return str(value)

    body = [[cell(row.get(c)) for c in columns] for row in rows]
    widths = [max(len(c), *(len(line[k]) for line in body)) for k, c in enumerate(columns)]
    lines = ["  ".join(c.ljust(w) for c, w in zip(columns, widths))]
    lines += ["  ".join(v.ljust(w) for v, w in zip(line, widths)) for line in body]
    return "\n".join(lines)


def _mean_sd_text(row: dict[str, Any], key: str, spec: str) -> str:
    mean, sd = row[f"{key}_mean"], row[f"{key}_sd"]
    if mean is None:
        return "-"
    return f"{mean:{spec}} ({'-' if sd is None else format(sd, spec.lstrip('+'))})"


def _table1_text(result) -> str:
    rows = []
    for row in result.table1:
        line: dict[str, Any] = {"motion": row["motion"].replace("-", "->")}
        for subject in result.subjects:
            cell = row[subject]
            if cell["mean"] is None:
                line[subject] = "-" if cell["n"] == 0 else "straight"
            else:
                sd = "-" if cell["sd"] is None else f"{cell['sd']:.3f}"
                line[subject] = f"{cell['mean']:+.3f} m (SD {sd}, n {cell['n']})"
        line["signs"] = row["signs"] + (" agree" if row["signs_agree"] else " differ")
        rows.append(line)
    return _text_table(rows)


def cmd_analyze(args: argparse.Namespace) -> int:
    """Analyse recorded trials as in the paper: a session of subjects and motions."""
    from .experiment import AnalysisOptions, analyze, load_session
    from .handle import Handle

    if args.motion_tolerance is not None and not args.motion_tolerance > 0:
        raise InputError(
            f"--motion-tolerance must be a positive distance [m], got {args.motion_tolerance}"
        )
    out = check_output_dir(args.out or Path("results") / f"analysis-{args.motion or 'session'}")
    session = load_session(
        *args.files,
        subject_from=args.subject_from,
        subject_pattern=args.subject_pattern,
        motion=args.motion,
        manifest=args.manifest,
        **({"tolerance_m": args.motion_tolerance} if args.motion_tolerance else {}),
    )
    handle = Handle.named(args.handle)
    options = AnalysisOptions(cutoff_hz=args.cutoff, zero_phase=not args.causal, handle=handle)
    result = analyze(session, options=options)
    force_subjects = args.force_subjects.split(",") if args.force_subjects else None
    with replace_dir(out) as partial:  # an analysis replaces an earlier one whole, or not at all
        result.save(partial, force_subjects=force_subjects)
    summary = json.loads((out / "summary.json").read_text())
    tolerance = summary["motion_tolerance"]
    print(
        f"{summary['trials']} trials analysed in {summary['groups']} groups "
        f"({len(summary['subjects'])} subjects, {len(summary['motions'])} motions), "
        f"{len(summary['rejected'])} rejected "
        f"({len(summary['unmatched'])} matching no motion within "
        f"{tolerance['position_m']:g} m / {tolerance['orientation_rad']:g} rad)"
    )
    if result.trials:
        table = result.table
        columns = [c for c in table[0] if c != "file"]
        if len(table) <= PRINTED_TRIAL_ROWS:
            print("\nTrials\n" + _text_table(table, columns))
        else:
            print(f"\nTrials: {len(table)} rows in {out / 'trials.csv'}")
        compact = [
            {
                "subject": row["subject"],
                "motion": row["motion"],
                "n": row["n"],
                "duration_s": _mean_sd_text(row, "duration_s", ".3f"),
                "fint_peak_N": _mean_sd_text(row, "fint_peak_N", ".2f"),
                "radius_m": _mean_sd_text(row, "radius_of_curvature_m", "+.3f"),
            }
            for row in summary["by_motion"]
        ]
        print("\nPer subject and motion: mean (SD); all columns in by_motion.csv")
        print(_text_table(compact))
        print("\nTable 1: signed radius of curvature (counter-clockwise positive)")
        print(_table1_text(result))
    for item in summary["rejected"]:
        _say(f"  rejected ({item['reason']}) {item['error']}")
    print(f"\nfiles in {out}/ (figures listed in {out / 'figures' / 'index.md'})")
    _write_json(args.json, summary)
    if not result.trials:
        shown = ", ".join(args.files) if len(args.files) <= 3 else f"{len(args.files)} inputs"
        raise InputError(
            f"{shown}: no trial could be analysed ({len(summary['rejected'])} rejected, "
            f"listed above and in {out / 'summary.json'})"
        )
    return EXIT_OK


def cmd_simulate_trials(args: argparse.Namespace) -> int:
    """Synthetic recordings made from a model prediction."""
    import numpy as np

    from .experiment import Bend, simulate_trials

    if args.grip_speed is not None and args.grip_acceleration is not None:
        raise InputError("give --grip-speed or --grip-acceleration, not both")
    grip = {}
    if args.grip_speed is not None:
        grip = {"grip_gain": args.grip_speed, "grip_on": "speed"}
    elif args.grip_acceleration is not None:
        grip = {"grip_gain": args.grip_acceleration, "grip_on": "acceleration"}
    elif args.grip_base is not None:
        raise InputError("--grip-base goes with --grip-speed or --grip-acceleration")
    bend = Bend(skew=args.skew, radius_m=args.radius, grip_base_N=args.grip_base, **grip)
    if args.seed < 0:
        raise InputError(f"--seed must be an integer >= 0, got {args.seed}")
    out = check_output_dir(args.out)  # before the solve: a bad folder wastes no work
    system = _system_from_args(args)
    task = _task_from_args(args)
    if bend.radius_m is not None:  # refused before the solve, not after
        from .experiment import bow_path

        bow_path(np.zeros((1, 2)), task.start, task.goal, bend.radius_m)
    solution = _progress_solve(system, task, args)
    if solution.status != "solved":
        _say(f"bimanual: {solution.status}: {solution.message}")
        return EXIT_PROBLEM
    with replace_dir(out) as partial:  # a new set of trials replaces the old one whole
        paths = simulate_trials(
            solution,
            partial,
            trials=args.trials,
            seed=args.seed,
            kinematics=args.kinematics,
            bend=bend,
        )
    print(f"wrote {len(paths)} trials ({args.kinematics}) and truth.json into {out}/")
    return EXIT_OK


def _analysed_trials(
    files: list[str], motion: str | None, cutoff_hz: float, need_all: bool = False
):
    """Read and analyse trial files (low-pass at ``cutoff_hz``); a file that cannot be analysed
    is an input error naming it (every file when ``need_all``, else only when none can be)."""
    from .experiment import analyze, load_trials
    from .experiment.analysis import AnalysisOptions

    result = analyze(
        load_trials(*files), motion=motion, options=AnalysisOptions(cutoff_hz=cutoff_hz)
    )
    if result.rejected and (need_all or not result.trials):
        first = result.rejected[0]
        raise InputError(
            first["error"]
            if first["file"] in first["error"]
            else f"{first['file']}: {first['error']}"
        )
    return result


def _fint_mode(text: str | None):
    if text is None:
        return "auto"
    if text.strip().lower() in ("measured", "free"):
        return text.strip().lower()
    values = _end_values(text, "--fint")
    return (values[0], values[-1])


def _add_fit_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--motion", metavar="A-B", help="the motion, for its significant components"
    )
    parser.add_argument(
        "--fint",
        metavar="MODE",
        help="boundary interaction force: measured (default when the trial has force columns), "
        "free (default without), or START,END (either may be free)",
    )
    parser.add_argument(
        "--cutoff",
        type=float,
        default=7.5,
        metavar="HZ",
        help="low-pass design cutoff of the trials' analysis [Hz] (default 7.5, the paper's); "
        "the boundary state is measured on the filtered recording",
    )
    parser.add_argument("--nodes", type=int, default=100, help="shooting intervals N (default 100)")
    parser.add_argument("--no-compile", action="store_true", help="do not compile the NLP to C")
    parser.add_argument("--out", metavar="DIR", required=True, help="output folder")


def cmd_predict(args: argparse.Namespace) -> int:
    """Predict a recorded trial from its own boundary state and measure the fit."""
    import numpy as np

    from .fit import predict_trial

    system = _system_from_args(args)
    result = _analysed_trials(args.files, args.motion, args.cutoff)
    for item in result.rejected:
        _say(f"  skipped {item['error']}")
    trials = result.trials
    if args.pick == "random":
        index = int(np.random.default_rng(args.seed).integers(len(trials)))
    else:
        index = 0
    trial = trials[index]
    _say(f"predicting {trial.file} (trial {index + 1} of {len(trials)}, {args.cost}) ...")
    fit = predict_trial(
        system,
        trial,
        cost=args.cost,
        fint=_fint_mode(args.fint),
        group=trials if len(trials) > 1 else None,
        nodes=args.nodes,
        compile=False if args.no_compile else "auto",
    )
    fit.info["picked"] = {
        "method": args.pick,
        "seed": args.seed if args.pick == "random" else None,
        "index": index,
        "of": len(trials),
        "files": [t.file for t in trials],
    }
    fit.info["analysis"] = {"cutoff_hz": args.cutoff}
    out = fit.save(args.out)
    m = fit.metrics
    print(f"trial {trial.file}: {fit.solution.status}")
    print(f"path RMSE          {1000 * m['path_rmse_m']:.2f} mm")
    print(f"velocity RMSE      {1000 * m['velocity_rmse_mps']['overall']:.1f} mm/s")
    print(f"peak speed error   {100 * m['peak_speed_error']:+.1f} %")
    print(f"peak time error    {1000 * m['peak_time_error_s']:+.0f} ms")
    if "fint_rmse_N" in m:
        print(f"fint RMSE          {m['fint_rmse_N']:.2f} N")
    print(f"files in {out}/")
    if fit.solution.status != "solved":
        _say(f"bimanual: {fit.solution.status}: {fit.solution.message}")
        return EXIT_PROBLEM
    return EXIT_OK


def cmd_identify(args: argparse.Namespace) -> int:
    """Identify the weights of a cost mix from recorded trials."""
    from .identification import identify

    system = _system_from_args(args)
    terms = [t.strip() for t in args.terms.split(",") if t.strip()]
    result = _analysed_trials(args.files, args.motion, args.cutoff, need_all=True)
    started = time.perf_counter()

    def progress(done: int, total: int, what: str) -> None:
        _say(f"  [{done}/{total}] {what} ({time.perf_counter() - started:.0f} s)")

    identification = identify(
        system,
        result.trials,
        terms=terms,
        fint=_fint_mode(args.fint),
        nodes=args.nodes,
        resolution=args.resolution,
        bootstrap=args.bootstrap,
        seed=args.seed,
        progress=progress,
        compile=False if args.no_compile else "auto",
    )
    identification.options["analysis"] = {"cutoff_hz": args.cutoff}
    out = identification.save(args.out)
    weights = ", ".join(f"{k} {v:.3f}" for k, v in identification.weights.items())
    print(f"weights: {weights}")
    for term, (low, high) in identification.ci95.items():
        print(f"  95 % CI {term}: [{low:.3f}, {high:.3f}]")
    print(f"fit error {identification.fit_error:.4g}, leave-one-out {identification.loo_error:.4g}")
    print(identification.identifiability["message"])
    print(f"files in {out}/ ({identification.time_s:.1f} s)")
    return EXIT_OK


# -- parser ------------------------------------------------------------------------------------


def _add_inspect_command(add) -> None:
    inspect = add(
        "inspect", cmd_inspect, "print the system: segments, masses, shoulders, reach, targets"
    )
    _add_system_options(inspect)
    inspect.add_argument(
        "--out", metavar="DIR", help="also write DIR/system.json and the URDF copies"
    )


def _add_urdf_command(add) -> None:
    urdf = add(
        "urdf", cmd_urdf, "write left and right arm URDFs from anthropometrics (de Leva 1996)"
    )
    urdf.add_argument("--height", type=float, help="body height [m]")
    urdf.add_argument("--mass", type=float, help="body mass [kg]")
    urdf.add_argument("--sex", default="male", choices=("male", "female"))
    urdf.add_argument("--name", default="subject", help="label of the subject")
    urdf.add_argument("--subject", metavar="FILE", help="subject TOML instead of --height/--mass")
    urdf.add_argument("--out", metavar="DIR", required=True, help="output folder")


def _add_solve_command(add) -> None:
    solve = add("solve", cmd_solve, "predict a movement with the minimum torque-change model")
    _add_task_options(solve)
    _add_system_options(solve)
    solve.add_argument("--out", metavar="DIR", help="output folder (default results/<motion>)")
    solve.add_argument(
        "--no-figures",
        action="store_true",
        help="data files only, no figures (in Python, bm.Solution.load(DIR).plot(DIR) draws them)",
    )
    _add_json_option(solve)


def _add_distribute_command(add) -> None:
    dist = add(
        "distribute",
        cmd_distribute,
        "per-instant force distribution (ProxSuite QPs) on a solved trajectory",
    )
    dist.add_argument("result_dir", metavar="RESULT_DIR", help="folder written by bimanual solve")
    _add_distribution_options(dist)
    dist.add_argument(
        "--fn-min", type=float, default=0.0, help="lower bound of each palm normal force [N]"
    )
    dist.add_argument("--out", metavar="DIR", help="output folder (default RESULT_DIR)")
    _add_json_option(dist)


def _add_compare_command(add) -> None:
    comp = add(
        "compare",
        cmd_compare,
        "global optimal control against local per-instant QPs on its trajectory",
    )
    _add_task_options(comp)
    _add_system_options(comp)
    _add_distribution_options(comp)
    comp.add_argument(
        "--out", metavar="DIR", help="output folder (default results/compare-<motion>)"
    )
    _add_json_option(comp)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="bimanual",
        description="Two arms moving an object held between their open palms: predict, "
        "distribute forces, analyse experiments.",
    )
    parser.add_argument("--version", action="version", version=f"bimanual {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress details")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    def add(name: str, handler: Callable[[argparse.Namespace], int], help_text: str):
        sub = commands.add_parser(name, help=help_text, description=help_text)
        sub.set_defaults(handler=handler)
        return sub

    _add_inspect_command(add)
    _add_urdf_command(add)
    _add_solve_command(add)
    _add_distribute_command(add)
    _add_compare_command(add)

    analyze = add(
        "analyze",
        cmd_analyze,
        "analyse recorded trials as in the paper (section 2): a session of subjects and motions",
    )
    analyze.add_argument(
        "files",
        nargs="+",
        metavar="DIR_OR_FILES",
        help="session folders (one folder per subject), trial CSV files or glob patterns",
    )
    analyze.add_argument(
        "--motion",
        metavar="A-B",
        help="the motion of every trial (default: a motion column, the manifest, or detected "
        "from the start and end poses)",
    )
    analyze.add_argument(
        "--subject-from",
        default="folder",
        choices=("folder", "column", "pattern"),
        help="subject of each trial: its folder (default), its 'subject' column, or "
        "--subject-pattern matched on its path",
    )
    analyze.add_argument(
        "--subject-pattern",
        default=r"(?P<subject>S\d+)",
        metavar="REGEX",
        help="regular expression for --subject-from pattern (group 'subject', else the first "
        "group, else the match; default (?P<subject>S\\d+))",
    )
    analyze.add_argument("--manifest", metavar="FILE", help="CSV with file, subject, motion")
    analyze.add_argument(
        "--motion-tolerance",
        type=float,
        metavar="M",
        help="largest distance of a trial's start or end pose from its target [m] (default 0.04)",
    )
    analyze.add_argument(
        "--force-subjects",
        metavar="S3,S4",
        help="subjects drawn in the force figures (default: all)",
    )
    analyze.add_argument(
        "--handle", default="light", help="handle of models/handles.toml (sensor placement)"
    )
    analyze.add_argument(
        "--cutoff", type=float, default=7.5, help="low-pass design cutoff [Hz] (default 7.5)"
    )
    analyze.add_argument(
        "--causal", action="store_true", help="causal filter instead of zero-phase"
    )
    analyze.add_argument(
        "--out", metavar="DIR", help="output folder (default results/analysis-session)"
    )
    _add_json_option(analyze)

    simulate = add(
        "simulate-trials",
        cmd_simulate_trials,
        "write synthetic trials made from a model prediction",
    )
    _add_task_options(simulate)
    _add_system_options(simulate)
    simulate.add_argument("--trials", type=int, default=10, help="number of trials (default 10)")
    simulate.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    simulate.add_argument("--kinematics", default="encoders", choices=KINEMATICS)
    bend = simulate.add_argument_group("departures from the model")
    bend.add_argument(
        "--skew",
        type=float,
        default=0.0,
        help="timing skew in (-0.5, 0.5]: > 0 brings the velocity peak early (default 0)",
    )
    bend.add_argument(
        "--radius",
        type=float,
        metavar="R",
        help="bow the path on a circle of signed radius R [m] (counter-clockwise positive)",
    )
    bend.add_argument(
        "--grip-speed",
        type=float,
        metavar="K",
        help="interaction force f0 + K |v| [K in N s/m]",
    )
    bend.add_argument(
        "--grip-acceleration",
        type=float,
        metavar="K",
        help="interaction force f0 + K |a| [K in N s^2/m]",
    )
    bend.add_argument(
        "--grip-base",
        type=float,
        metavar="F0",
        help="f0 of the grip [N] (default: the model's interaction force at the start)",
    )
    simulate.add_argument("--out", metavar="DIR", required=True, help="output folder")

    predict = add(
        "predict",
        cmd_predict,
        "predict a recorded trial from its own boundary state and measure the fit (paper 4.2)",
    )
    predict.add_argument(
        "files", nargs="+", metavar="FILES", help="trial CSV files or glob patterns"
    )
    predict.add_argument(
        "--pick",
        default="first",
        choices=("first", "random"),
        help="which trial to predict; the others give the across-trial SD (default first)",
    )
    predict.add_argument("--seed", type=int, default=0, help="seed of --pick random")
    predict.add_argument(
        "--cost", default="torque_change", help="cost, e.g. torque_change+0.1*min_jerk"
    )
    _add_fit_options(predict)
    _add_system_options(predict)

    ident = add("identify", cmd_identify, "identify the weights of a cost mix from recorded trials")
    ident.add_argument("files", nargs="+", metavar="FILES", help="trial CSV files or glob patterns")
    ident.add_argument(
        "--terms",
        default="torque_change,min_jerk",
        help="cost terms to mix (default torque_change,min_jerk)",
    )
    ident.add_argument(
        "--resolution", type=int, default=None, help="grid steps per weight (default by terms)"
    )
    ident.add_argument(
        "--bootstrap", type=int, default=200, help="bootstrap resamples of the trials (default 200)"
    )
    ident.add_argument("--seed", type=int, default=0, help="seed of the bootstrap")
    _add_fit_options(ident)
    _add_system_options(ident)

    from .sweeps.cli import add_sweep_command  # sweeps: bimanual sweep SPEC.toml --out DIR

    add_sweep_command(add)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    # the command line only writes figure files: a non-interactive backend, unless the user set one
    os.environ.setdefault("MPLBACKEND", "Agg")
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING, format="%(message)s"
    )
    if not getattr(args, "handler", None):
        parser.print_help()
        return EXIT_INPUT
    try:
        return args.handler(args)
    except InputError as error:
        _say(f"bimanual: error: {error}")
        return EXIT_INPUT
    except ProblemError as error:
        _say(f"bimanual: {error}")
        return EXIT_PROBLEM
    except KeyboardInterrupt:
        _say("bimanual: interrupted; earlier results are as they were")
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # output piped into a reader that stopped (``| head``)
        sys.stderr.close()
        return EXIT_OK


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
