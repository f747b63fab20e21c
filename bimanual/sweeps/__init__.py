"""Sweeps: many cases of the optimal control model on Dask, a row per case.

`SweepSpec` holds the grid (subjects x motions x masses x mu x durations x costs), `sweep`
runs it and returns a pandas DataFrame, `plot_sweep` draws any column against any swept
parameter. The command line's ``bimanual sweep SPEC.toml --out DIR`` is `cli.cmd_sweep`.
"""

from .figures import plot_sweep
from .run import COMPILE_BREAK_EVEN, sweep
from .spec import Case, SweepSpec, all_motions

__all__ = ["COMPILE_BREAK_EVEN", "Case", "SweepSpec", "all_motions", "plot_sweep", "sweep"]
