"""The ``bimanual`` command line.

Exit status: 0 on success, 2 for bad input (one line naming the input), 3 when the problem is
infeasible or a solver fails (one line naming the solver status and the binding constraint),
130 when interrupted (Ctrl-C), 1 when the figures' process fails (one line saying how). Output
paths are checked before any work starts, and results are written atomically
(`bimanual.output`): a failure or a Ctrl-C leaves earlier results as they were.

One module per command, each with ``add_parser(subparsers)`` and its handler ``cmd_<command>``;
the options they share are in `arguments` (and `fit_options`), the output in `report`. The
modules import only the standard library and light parts of the package at the top: the solvers
(CasADi, Pinocchio) are imported by the handlers, so that ``--help`` and the argument checks stay
fast.
"""

from __future__ import annotations

import argparse
import gc
import logging
import os
import sys
from collections.abc import Sequence
from typing import NoReturn

from .. import __version__
from ..errors import InputError, OptionError, ProblemError
from ..figure_worker import FigureProcessError
from . import (
    analyze,
    animate,
    compare,
    distribute,
    export,
    identify,
    inspect,
    predict,
    sample_data,
    scorecard,
    simulate_trials,
    solve,
    sweep,
    urdf,
)
from .arguments import unsupported_option_message
from .report import EXIT_FAILURE, EXIT_INPUT, EXIT_INTERRUPTED, EXIT_OK, EXIT_PROBLEM, say

COMMANDS = (
    inspect,
    urdf,
    solve,
    animate,
    distribute,
    compare,
    export,
    analyze,
    simulate_trials,
    sample_data,
    predict,
    identify,
    sweep,
    scorecard,
)
"""The command modules, in the order of ``bimanual --help``."""

DEFAULT_INTERRUPTED = "interrupted; earlier results are as they were"
"""What Ctrl-C leaves, unless the command's `KeyboardInterrupt` says otherwise (``args[0]``)."""


class _Parser(argparse.ArgumentParser):
    """argparse whose usage errors exit with status 2 and one line, as every input error."""

    def error(self, message: str) -> None:  # noqa: D401
        self.exit(EXIT_INPUT, f"bimanual: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="bimanual",
        description="Two arms moving an object held between their open palms: predict, "
        "distribute forces, analyse experiments.",
    )
    parser.add_argument("--version", action="version", version=f"bimanual {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress details")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for command in COMMANDS:
        command.add_parser(commands)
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
    except OptionError as error:  # a model's refusal, in the words of the command line
        say(f"bimanual: error: {unsupported_option_message(error)}")
        return EXIT_INPUT
    except InputError as error:
        say(f"bimanual: error: {error}")
        return EXIT_INPUT
    except OSError as error:  # the file system's refusal (a name too long, a device, a race)
        where = f"{error.filename}: " if error.filename else ""
        say(f"bimanual: error: {where}{error.strerror or error}")
        return EXIT_INPUT
    except ProblemError as error:
        say(f"bimanual: {error}")
        return EXIT_PROBLEM
    except FigureProcessError as error:  # the figures' process failed: the result is removed
        say(f"bimanual: error: {error}")
        return EXIT_FAILURE
    except KeyboardInterrupt as interrupt:  # a command may say what its interruption left
        say(f"bimanual: {interrupt.args[0] if interrupt.args else DEFAULT_INTERRUPTED}")
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # output piped into a reader that stopped (``| head``)
        sys.stderr.close()
        return EXIT_OK


def entry_point() -> NoReturn:
    """The ``bimanual`` executable and ``python -m bimanual.cli``: `main`, then exit with its
    status (130 for a Ctrl-C that came while `main` reported another one).

    Before the process ends, the objects the command made are moved out of the garbage
    collector's reach (`gc.freeze`): the collection the interpreter runs at exit over all of
    them (CasADi's and matplotlib's graphs) took about 0.07 s of ``bimanual solve``'s 1.1 s,
    for nothing. Exit handlers still run, and files are flushed and closed. `main` itself, which
    tests and scripts call in a process that goes on, freezes nothing.
    """
    try:
        status = main()
    except KeyboardInterrupt:
        status = 130
    gc.freeze()
    sys.exit(status)
