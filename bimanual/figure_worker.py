"""The figures of a planar solution drawn by a process of its own, while the command goes on.

``bimanual solve`` starts `FigureProcess` at once: the process imports matplotlib and the figure
code and draws a small figure (which loads the fonts) while the command solves. Once solved, the
command sends it the figures' data (`bimanual.figure_data.SolutionFigureData`, pickled) and the
result folder, writes the replay meanwhile, and waits for the PNG files (`FigureProcess.wait`):
the folder is complete when the command ends. The figures are those of `bimanual.plots`, drawn
by the same code as in the command's own process (the same bytes); where the system can fork,
a copy of the process, made once the data are in, draws half of them on the other core.

A failure in the figure process is raised in the command's (an `OSError` as itself, so that the
command line names the file; anything else as a `FigureProcessError` saying how in one line and
carrying the process's traceback as ``detail``); what a process that drew its figures wrote on
standard error (a warning) is passed on. The process runs in a session of its own and ignores
Ctrl-C: the command, interrupted, stops it and its copy (`FigureProcess.stop`) before it removes
its unfinished folder; a process whose command ended without sending anything reads the end of
its input and ends too.
"""

from __future__ import annotations

import atexit
import os
import pickle
import signal
import subprocess
import sys
import traceback
from pathlib import Path
from typing import Any

from .errors import BimanualError


class FigureProcessError(BimanualError, RuntimeError):
    """The figure process failed: the message says how in one line; ``detail`` holds the
    process's traceback or what it wrote on standard error."""

    def __init__(self, message: str, detail: str = "") -> None:
        super().__init__(message)
        self.detail = detail


def _last_line(text: str) -> str:
    lines = [line.strip() for line in text.strip().splitlines() if line.strip()]
    return lines[-1] if lines else ""


class FigureProcess:
    """A process that draws a solution's figures into a folder (see the module's text)."""

    def __init__(self, process: subprocess.Popen) -> None:
        self.process = process

    @classmethod
    def start(cls) -> FigureProcess:
        """Start the process: it imports and warms up matplotlib, then waits for its data."""
        package_root = str(Path(__file__).resolve().parents[1])  # this bimanual, not another
        bootstrap = (  # the working folder, "" first on the path of ``-c``, is not searched
            "import sys\n"
            "if sys.path[:1] == ['']:\n    del sys.path[0]\n"
            f"sys.path.insert(0, {package_root!r})\n"
            "from bimanual.figure_worker import serve\nserve()\n"
        )
        process = subprocess.Popen(
            [sys.executable, "-c", bootstrap],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            env={**os.environ, "MPLBACKEND": os.environ.get("MPLBACKEND", "Agg")},
            start_new_session=True,  # a group of its own: `stop` ends its forked copy too
        )
        return cls(process)

    def draw(self, data: Any, folder: str | Path) -> None:
        """Send ``data`` (a `SolutionFigureData`) and the folder to draw its figures into."""
        message = pickle.dumps({"data": data, "folder": str(folder)}, pickle.HIGHEST_PROTOCOL)
        stdin, self.process.stdin = self.process.stdin, None  # `wait` reads, writes no more
        try:
            with stdin:  # some 20 kB: in the pipe's buffer, while the process may still start
                stdin.write(message)
        except BrokenPipeError:  # it ended already: `wait` says how
            pass

    def wait(self) -> None:
        """Wait until the figures are written; raise the process's failure if it failed."""
        out, err = self.process.communicate()
        text = err.decode(errors="replace")
        try:
            answer = pickle.loads(out)
        except Exception:  # noqa: BLE001 - no answer: the process ended another way
            why = _last_line(text)
            raise FigureProcessError(
                f"the figure process ended with status {self.process.returncode} "
                "before writing the figures" + (f" ({why})" if why else ""),
                text,
            ) from None
        if "oserror" in answer:
            raise OSError(*answer["oserror"])
        if "error" in answer:
            error = answer["error"]
            raise FigureProcessError(f"drawing the figures failed: {_last_line(error)}", error)
        if text:  # a warning of the drawing
            sys.stderr.write(text)
            sys.stderr.flush()

    def stop(self) -> None:
        """End the process now (the command was interrupted or failed) and reap it."""
        try:  # the group: the process and its forked copy, which may outlive it
            os.killpg(self.process.pid, signal.SIGKILL)
        except ProcessLookupError:  # every one of them gone
            pass
        except (OSError, AttributeError):  # no process groups
            if self.process.poll() is None:
                self.process.kill()
        if self.process.returncode is None:
            self.process.communicate()


def _warm_up() -> None:
    """Draw a small figure into memory: fonts, the Agg canvas and the PNG writer loaded."""
    import io

    import matplotlib.pyplot as plt

    from .plots import FIGURE_DPI

    fig, ax = plt.subplots(figsize=(2, 2))
    ax.plot([0.0, 1.0], [0.0, 1.0], label="warm-up")
    ax.set(xlabel="x [m]", ylabel="y [m]", title="warm-up")
    ax.legend(fontsize=8)
    fig.savefig(io.BytesIO(), format="png", dpi=FIGURE_DPI)
    plt.close(fig)


FORKED = ("path.png", "velocity.png")
"""The figures a forked copy of the process draws, beside the others: about half the work
(of 1-3's five, path.png takes a third, torques.png a quarter, each other one a seventh)."""


def _draw(message: bytes) -> dict[str, Any]:
    """The figures of the message's data drawn into its folder; the answer to send back.

    Where the system can fork, a copy of this process (matplotlib loaded, fonts read) draws
    `FORKED` while this one draws the others, on two cores at once.
    """
    from .plots import SOLUTION_FIGURES

    try:
        request = pickle.loads(message)
        data, folder = request["data"], request["folder"]
    except Exception:  # noqa: BLE001 - any failure goes back to the command, whole
        return {"error": traceback.format_exc()}
    if not hasattr(os, "fork"):
        return _draw_files(list(SOLUTION_FIGURES), data, folder)
    read_end, write_end = os.pipe()
    copy = os.fork()
    if copy == 0:  # the copy: its answer through the pipe, then out without cleaning up
        try:
            os.close(read_end)
            with os.fdopen(write_end, "wb") as pipe:
                pipe.write(pickle.dumps(_draw_files(FORKED, data, folder)))
        finally:
            os._exit(0)
    os.close(write_end)
    answer = _draw_files([name for name in SOLUTION_FIGURES if name not in FORKED], data, folder)
    with os.fdopen(read_end, "rb") as pipe:
        theirs = pipe.read()
    os.waitpid(copy, 0)
    if "done" not in answer:
        return answer
    return pickle.loads(theirs) if theirs else {"error": "the forked copy drew nothing"}


def _draw_files(names: list[str], data: Any, folder: str) -> dict[str, Any]:
    """The figures ``names`` of ``data`` drawn into ``folder``; the answer to send back."""
    from .figures import close
    from .plots import SOLUTION_FIGURES, draw_figures

    try:
        close(draw_figures({name: SOLUTION_FIGURES[name] for name in names}, data, folder))
    except OSError as error:
        return {"oserror": (error.errno, error.strerror or str(error), error.filename)}
    except Exception:  # noqa: BLE001 - any failure goes back to the command, whole
        return {"error": traceback.format_exc()}
    return {"done": True}


def serve() -> None:
    """The figure process: warm up, read one message from standard input, draw, answer.

    Once answered, the process runs its exit handlers (matplotlib's removal of a temporary
    configuration folder, when it had to make one) and ends at once (`os._exit`), its output
    flushed: the command waits for its end, and the interpreter's own shutdown (matplotlib's
    objects collected, modules torn down) took about 0.12 s more, with nothing left to write.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the command stops this process itself
    _warm_up()
    message = sys.stdin.buffer.read()
    if not message:  # the command ended before it had figures to draw
        return
    sys.stdout.buffer.write(pickle.dumps(_draw(message)))
    sys.stdout.flush()
    atexit._run_exitfuncs()  # what a normal exit would run, without the interpreter's teardown
    sys.stderr.flush()
    os._exit(0)
