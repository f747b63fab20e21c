"""``bimanual distribute``: per-instant force distribution on a solved trajectory (planar or 3-D)."""

from __future__ import annotations

import argparse

from ..errors import InputError
from ..json_text import jsonable
from ..output import check_output_dir, check_output_file
from .arguments import add_command, add_distribution_options, add_json_option, distribution_values
from .report import EXIT_OK, EXIT_PROBLEM, number, report, report_infeasible, write_json
from .types import FORCE


def cmd_distribute(args: argparse.Namespace) -> int:
    """Per-instant force distribution on the trajectory of a solve (either model's result)."""
    from ..api import distribute, load_solution

    solution = load_solution(args.result_dir)
    if solution.status != "solved":
        raise InputError(
            f"{args.result_dir}: the solve there did not succeed (status {solution.status}"
            + (f": {solution.message}" if solution.message else "")
            + "); distribute needs a solved trajectory"
        )
    out = check_output_dir(
        args.out if args.out is not None else args.result_dir, replace=False, command=args.command
    )
    json_path = check_output_file(args.json)
    distribution = distribute(solution.system, solution, **_given(args))
    distribution.save(out)
    summary = jsonable(distribution.summary())
    report(args, _summary_line(summary) + f"; files in {out}/")
    write_json(json_path, summary)
    if summary.get("kind") == "spatial":
        return EXIT_OK if distribution.solved else EXIT_PROBLEM
    return report_infeasible(distribution)


def _summary_line(summary: dict) -> str:
    """One line of the distribution's summary (a 3-D one has cone margins, not friction ones)."""
    if summary.get("kind") == "spatial":
        return (
            f"{summary['qps']} QPs ({summary['objective']}, 3-D), {summary['infeasible']} "
            f"infeasible, {summary['failed']} failed, {summary['qps_per_s']:.0f} QPs/s, max "
            f"equality residual {number(summary['max_equality_residual_N'], '.1e')} N, min cone "
            f"margin {number(summary['min_cone_margin'], '.2e')}"
        )
    return (
        f"{summary['qps']} QPs ({summary['objective']}), {summary['infeasible']} infeasible, "
        f"{summary['qps_per_s']:.0f} QPs/s "
        f"({summary['proxsuite_iterations']['mean']:.1f} ProxSuite iterations per QP), "
        f"max equality residual {summary['max_equality_residual_N']:.1e} N, "
        f"min friction margin {number(summary['min_friction_margin_N'], '.3f')} N"
    )


def _given(args: argparse.Namespace) -> dict:
    """The distribution options the user gave (a model refuses one it does not take)."""
    given = distribution_values(args)
    if args.fn_min is not None:
        given["fn_min"] = args.fn_min
    return given


def add_parser(subparsers) -> argparse.ArgumentParser:
    dist = add_command(
        subparsers,
        "distribute",
        cmd_distribute,
        "per-instant force distribution (ProxSuite QPs) on a solved trajectory",
    )
    dist.add_argument("result_dir", metavar="RESULT_DIR", help="folder written by bimanual solve")
    add_distribution_options(dist)
    dist.add_argument(
        "--fn-min", type=FORCE, help="lower bound of each palm normal force [N] (default 0)"
    )
    dist.add_argument("--out", metavar="DIR", help="output folder (default RESULT_DIR)")
    add_json_option(dist)
    return dist
