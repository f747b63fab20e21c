"""``bimanual predict``: predict a recorded trial from its own boundary state and measure the fit."""

from __future__ import annotations

import argparse

from ..output import check_output_dir
from .arguments import (
    add_command,
    add_cost_options,
    add_grip_options,
    add_system_options,
    cost_option_values,
    grip_values,
    system_from_args,
)
from .fit_options import add_fit_options, analysed_trials, analysis_record, fint_mode
from .report import EXIT_OK, EXIT_PROBLEM, say, write_result
from .target_options import targets_from_args
from .types import SEED


def cmd_predict(args: argparse.Namespace) -> int:
    """Predict a recorded trial from its own boundary state and measure the fit."""
    import numpy as np

    from ..figures import save
    from ..fit import predict_trial

    out = check_output_dir(
        args.out, command=args.command
    )  # before the work: a bad folder wastes no solve
    system = system_from_args(args)
    targets = targets_from_args(args)
    result = analysed_trials(args.files, args.motion, args.cutoff, targets=targets)
    for item in result.rejected:
        say(f"  skipped {item['error']}")
    trials = result.trials
    if args.pick == "random":
        index = int(np.random.default_rng(args.seed).integers(len(trials)))
    else:
        index = 0
    trial = trials[index]
    say(f"predicting {trial.file} (trial {index + 1} of {len(trials)}, {args.cost}) ...")
    fit = predict_trial(
        system,
        trial,
        cost=args.cost,
        fint=fint_mode(args.fint),
        group=trials if len(trials) > 1 else None,
        nodes=args.nodes,
        compile=False if args.no_compile else "auto",
        **cost_option_values(args),
        **grip_values(args),
    )
    fit.info["picked"] = {
        "method": args.pick,
        "seed": args.seed if args.pick == "random" else None,
        "index": index,
        "of": len(trials),
        "files": [t.file for t in trials],
    }
    fit.info["analysis"] = analysis_record(args.cutoff, targets)
    out = write_result(
        out,
        fit.solution.status == "solved",
        lambda folder: save(fit, folder),
        command=args.command,
    )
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
        say(f"bimanual: {fit.solution.status}: {fit.solution.message}")
        return EXIT_PROBLEM
    return EXIT_OK


def add_parser(subparsers) -> argparse.ArgumentParser:
    predict = add_command(
        subparsers,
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
    predict.add_argument("--seed", type=SEED, default=0, help="seed of --pick random")
    predict.add_argument(
        "--cost", default="torque_change", help="cost, e.g. torque_change+0.1*min_jerk"
    )
    add_cost_options(predict)
    add_fit_options(predict)
    add_grip_options(predict)
    add_system_options(predict, spatial=False)
    return predict
