"""The toolkit's entry points for either model: one call, the system says which model solves.

`solve`, `distribute`, `compare` and `load_solution` take a planar `BimanualSystem` or a 3-D
`SpatialSystem` alike and hand the work to the system's model (`bimanual.models`): its optimal
control, per-instant QPs, comparison and result reader. An option the model does not support is
an `InputError` naming the option and the model. `from_robot` and `from_robots` build 3-D
systems of example-robot-data's arms.

**Threads and processes.** `solve`, `distribute` and `compare` may be called from several
threads at once, with one system or several: each returns what it returns alone (the same
objective, iterations and arrays). Their NLP solves run one at a time
(`bimanual.transcription.solver.SOLVER_LOCK`: IPOPT's CasADi instance, shared by every solve of
a cached problem, is not re-entrant); the rest of their work runs side by side. For solves in
parallel use processes (`concurrent.futures.ProcessPoolExecutor`, ``multiprocessing``,
joblib): systems, solutions, distributions and comparisons of both models pickle, as their
descriptions (URDF texts, Pinocchio models, numbers); the CasADi functions are built again in
the process that unpickles them, which solves as this one does.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .errors import InputError
from .interrupts import watch_sigint
from .models import model_named, model_of
from .options import OcpOptions, gather_options
from .protocols import Result
from .readers import read_json_object


def solve(
    system: Any,
    task: Any,
    cost: str | dict[str, float] = "torque_change",
    nodes: int | None = None,
    solver: str | None = None,
    warm_start: Any = None,
    options: OcpOptions | None = None,
    **option_values: Any,
) -> Result:
    """Predict the movement and palm forces of ``task`` with the optimal control model.

    Safe to call from several threads at once: each call returns what it returns alone; the
    NLP solves of concurrent calls take turns (see the module). The system and the solution
    pickle, for solves in other processes.

    Args:
        system: the two arms and the object (`BimanualSystem` or `SpatialSystem`).
        task: the boundary state at both ends and the duration (`bimanual.Task`).
        cost: a cost name, a weighted sum such as ``"torque_change+0.1*min_jerk"``, or a dict
            (`bimanual.costs`); default the paper's minimum torque-change.
        nodes: number of shooting intervals ``N`` (the model's default when not given).
        solver: ``"ipopt"`` or ``"fatrop"`` (planar model).
        warm_start: a previous solution of the same model to start from (resampled to ``N``).
        options: all options at once (`OcpOptions`); ``nodes``, ``solver`` and
            ``option_values`` set single fields instead and must agree with ``options``.

    Returns:
        A checked solution (`Solution` or `SpatialSolution`): ``status`` is ``"solved"`` only
        when the solver converged and every check holds.

    Raises:
        InputError: bad task or options, an option the model does not support, an unreachable
            start or goal (before any solve).
        InfeasibleProblemError: the end grips violate the friction or palm limits.

    Examples:
        >>> import bimanual as bm
        >>> system = bm.BimanualSystem.default()
        >>> solution = bm.solve(system, bm.Task.parse_motion("1-3"), nodes=20, compile=False)
        >>> solution.status
        'solved'
        >>> print(float(solution.forces.fint[0]))  # the task's end grip [N]
        10.0
    """
    model = model_of(system)
    options = gather_options(options, nodes=nodes, solver=solver, **option_values)
    # CasADi may swallow a Ctrl-C that comes while it builds the problem (it checks for it
    # inside its own code and goes on): a recorded one is raised once the solve returns
    with watch_sigint() as interrupted:
        try:
            solution = model.call(
                "solve", system, task, cost=cost, warm_start=warm_start, options=options
            )
        except Exception:
            # a Ctrl-C raised inside C code (CasADi's SWIG wrappers) comes out as another
            # exception, a SystemError "returned a result with an exception set": it is the
            # interrupt
            if interrupted():
                raise KeyboardInterrupt from None
            raise
    if interrupted():
        raise KeyboardInterrupt
    return solution


def distribute(system: Any, trajectory: Any, **options: Any) -> Any:
    """Palm forces and joint torques at every instant of ``trajectory``, by per-instant QPs.

    The planar model takes ``objective``, ``facets``, ``fn_min``, ``cop_limit``,
    ``torque_weights``, ``fint_weight`` and ``torque_limits``
    (`bimanual.distribution.distribute`); the 3-D model ``objective`` (``"min_torque"``),
    ``fn_min`` and ``torque_limits`` (`bimanual.spatial.distribution.distribute_spatial`).
    Any other option is an `InputError` naming it and the model. Safe to call from several
    threads at once (each call makes its own ProxSuite QPs; each thread has its own Pinocchio
    workspaces); the result pickles.

    Examples:
        >>> import bimanual as bm
        >>> system = bm.BimanualSystem.default()
        >>> solution = bm.solve(system, bm.Task.parse_motion("1-3"), nodes=20, compile=False)
        >>> distribution = bm.distribute(system, solution)  # one QP per node of the solution
        >>> sorted(set(distribution.status_per_instant)), len(distribution.t)
        (['solved'], 21)
    """
    return model_of(system).call("distribute", system, trajectory, **options)


def compare(system: Any, task: Any, **options: Any) -> Any:
    """Solve ``task`` globally, then distribute the forces per instant on its trajectory.

    ``objective`` and ``distribution_options`` go to the per-instant QPs (`distribute`), the
    rest to `solve`; returns a `bimanual.comparison.Comparison` (planar) or a
    `bimanual.spatial.compare.SpatialComparison` (3-D).

    Examples:
        >>> import bimanual as bm
        >>> system = bm.BimanualSystem.default()
        >>> comparison = bm.compare(system, bm.Task.parse_motion("1-3"), nodes=20, compile=False)
        >>> comparison.global_solution.status, comparison.local.summary()["failed"]
        ('solved', 0)
        >>> comparison.fint_difference.shape  # local minus global fint at every node [N]
        (21,)
    """
    return model_of(system).call("compare", system, task, **options)


def load_solution(result_dir: str | Path) -> Result:
    """The solution in a result folder of `solve` (either model, by its ``system.json``).

    Examples:
        >>> import bimanual as bm
        >>> system = bm.BimanualSystem.default()
        >>> solution = bm.solve(system, bm.Task.parse_motion("1-3"), nodes=20, compile=False)
        >>> folder = bm.save(solution, "results/1-3", figures=False)
        >>> bm.load_solution(folder).status
        'solved'
    """
    path = Path(result_dir) / "system.json"
    if not Path(result_dir).is_dir():
        raise InputError(f"{result_dir}: not a folder (a result folder of bimanual solve)")
    if not path.exists():
        raise InputError(
            f"{result_dir}: system.json not found (not a result folder of bimanual solve)"
        )
    description = read_json_object(path, "system.json file")
    kind = description.get("kind", "planar")
    return model_named(kind, f"{path}: ").function("load_solution")(result_dir)


def from_robot(name: str, subject: Any = None, **kwargs: Any) -> Any:
    """Both arms of one example-robot-data robot (``"baxter"``, ``"human"``, or two copies of
    ``"panda"``) as a 3-D `SpatialSystem` (`bimanual.robots`).

    Examples:
        >>> import bimanual as bm
        >>> system = bm.from_robot("panda")  # two Panda arms at their default bases
        >>> type(system).__name__, sorted(system.arms)
        ('SpatialSystem', ['left', 'right'])
    """
    from .spatial.system import SpatialSystem

    return SpatialSystem.from_robot(name, subject=subject, **kwargs)


def from_robots(left: str, right: str | None = None, bases: Any = None, **kwargs: Any) -> Any:
    """One arm of each of two robots (or two of one) at the ``bases`` placements, as a 3-D
    `SpatialSystem`.

    Examples:
        >>> import bimanual as bm
        >>> type(bm.from_robots("panda")).__name__  # the right arm defaults to the left's robot
        'SpatialSystem'
    """
    from .spatial.system import SpatialSystem

    return SpatialSystem.from_robots(left, right, bases=bases, **kwargs)
