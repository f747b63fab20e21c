"""``bimanual compare``: global optimal control against local per-instant QPs on its trajectory."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..json_text import jsonable
from ..output import check_output_dir, check_output_file
from .arguments import (
    add_command,
    add_distribution_options,
    add_json_option,
    add_system_options,
    add_task_options,
    distribution_values,
    ocp_values,
    robot_system_from_args,
    system_from_args,
    task_from_args,
)
from .report import (
    EXIT_OK,
    EXIT_PROBLEM,
    number,
    report,
    report_infeasible,
    say,
    write_json,
    write_result,
)
from .target_options import targets_from_args, write_target_record


def cmd_compare(args: argparse.Namespace) -> int:
    """Global optimal control against local QPs on the same trajectory."""
    from ..api import compare
    from ..figures import save

    # the set the motion names targets of, which targets.json records (None: the shipped one)
    targets = targets_from_args(args) if args.motion else None
    task = task_from_args(args, targets)
    default = Path("results") / f"compare-{task.name}"
    out = check_output_dir(args.out if args.out is not None else default, command=args.command)
    json_path = check_output_file(args.json)
    robots = robot_system_from_args(args)
    system = robots if robots is not None else system_from_args(args)
    distribution = distribution_values(args)
    objective = distribution.pop("objective", "min_torque")
    if args.fn_min is not None:  # the palms' least normal force, globally and per instant
        distribution["fn_min"] = args.fn_min
    where = f" in 3-D ({args.robot})" if robots is not None else ""
    say(f"solving {task.name} globally{where}, then {objective} per instant ...")
    comparison = compare(
        system,
        task,
        cost=args.cost,
        objective=objective,
        distribution_options=distribution,
        **ocp_values(args),
    )
    # the planar comparison draws the global solution's path between the targets; the 3-D one
    # draws no path
    figure_options = {"targets": targets} if robots is None else {}

    def write(folder: Path) -> None:
        save(comparison, folder, **figure_options)
        write_target_record(folder, targets)

    out = write_result(
        out, comparison.global_solution.status == "solved", write, command=args.command
    )
    summary = jsonable(comparison.summary())
    for key in (
        "fint_rmse_N",
        "fint_max_abs_diff_N",
        "torque_change_cost_local",
        "torque_change_cost_global",
    ):
        report(args, f"{key:<28} {number(summary[key], '.4g')}")
    report(args, f"files in {out}/")
    write_json(json_path, summary)
    if comparison.global_solution.status != "solved":
        say(f"bimanual: {comparison.global_solution.status}: {comparison.global_solution.message}")
        return EXIT_PROBLEM
    if robots is not None:
        return EXIT_OK if comparison.local.solved else EXIT_PROBLEM
    return report_infeasible(comparison.local)


def add_parser(subparsers) -> argparse.ArgumentParser:
    comp = add_command(
        subparsers,
        "compare",
        cmd_compare,
        "global optimal control against local per-instant QPs on its trajectory",
    )
    add_task_options(comp)
    add_system_options(comp)
    add_distribution_options(comp)
    comp.add_argument(
        "--out", metavar="DIR", help="output folder (default results/compare-<motion>)"
    )
    add_json_option(comp)
    return comp
