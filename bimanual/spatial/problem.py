"""The NLP of the 3-D model: the 3-D interval model laid out by the multiple-shooting transcription.

`SpatialProblem` is `bimanual.transcription.shooting.MultipleShooting` of the 3-D interval model
(`bimanual.spatial.interval`), as `bimanual.planar_nlp.ShootingProblem` is of the planar one:
the same stage-by-stage layout (`bimanual.transcription.layout`), with the palms' contact
variables as the algebraic variables of the nodes 1..N-1,

    w = [x_0, u_0, x_1, u_1, c_1, ..., x_{N-1}, u_{N-1}, c_{N-1}, x_N],

constraints stage by stage ``[defect 0, closure at node 0 and start grips, (defect k, path at
node k) for k = 1..N-1, goal grips and goal self-motion at rest]`` and parameters
``[h, w_start, w_goal, null directions]`` (`bimanual.spatial.ocp` states the problem). This
module adds what is the 3-D model's own: the variable bounds of a task and the packing of
states, controls and contact variables. IPOPT's settings, the Ctrl-C guard, the problem cache
and the outcome of a solve are the transcription's, as for the planar model.
"""

from __future__ import annotations

import time
from collections import OrderedDict

import numpy as np

from ..options import OcpOptions
from ..task import Task
from ..transcription import MultipleShooting, cached_problem
from .interval import (  # noqa: F401  (the names of the 3-D NLP, as before)
    CONE_SMOOTHING_N,
    HESSIAN_REGULARIZATION,
    STATE_REGULARIZATION,
    SpatialIntervalModel,
    corner_variables,
    ray_matrix,
    wrench_cone_matrix,
)
from .system import SpatialSystem


class SpatialProblem(MultipleShooting):
    """The NLP of one system and options, built once, solved for many tasks."""

    def __init__(self, system: SpatialSystem, options: OcpOptions):
        started = time.perf_counter()
        self.system = system
        self.interval = SpatialIntervalModel(system, options)
        self.corners, self.implicit = self.interval.corners, self.interval.implicit
        self.path_lower, self.path_upper = self.interval.path_lower, self.interval.path_upper
        self.path_names = self.interval.path_names
        super().__init__(self.interval, options, "spatial")
        self.layout = (system.nx, system.nu, options.nodes)
        self.build_time = time.perf_counter() - started

    def variable_bounds(self, task: Task):
        system, options = self.system, self.options
        nx, nu, n = self.layout
        lower = np.full((nx, n + 1), -np.inf)
        upper = np.full((nx, n + 1), np.inf)
        nl, nr = system.sizes
        index = np.arange(nx)
        p_i, ql_i, qr_i, pd_i, qdl_i, qdr_i, tl_i, tr_i = system.split(index)
        arms = system.arms
        if options.joint_limits:
            for idx, arm in ((ql_i, arms["left"]), (qr_i, arms["right"])):
                lower[idx, :] = np.maximum(arm.lower, -1e6)[:, None]
                upper[idx, :] = np.minimum(arm.upper, 1e6)[:, None]
        if options.velocity_limits:
            for idx, arm in ((qdl_i, arms["left"]), (qdr_i, arms["right"])):
                limit = np.where(arm.velocity_limit > 0, arm.velocity_limit, np.inf)
                lower[idx, :], upper[idx, :] = -limit[:, None], limit[:, None]
        for idx, arm in ((tl_i, arms["left"]), (tr_i, arms["right"])):
            limit = np.full(arm.nq, np.inf)
            if options.torque_limits:  # the URDF's effort limits
                limit = np.where(arm.effort_limit > 0, arm.effort_limit, np.inf)
            if options.torque_limit is not None:  # one bound on every joint
                limit = np.minimum(limit, options.torque_limit)
            lower[idx, :], upper[idx, :] = -limit[:, None], limit[:, None]
        # start: pose, rest; goal: pose, handle at rest, and (in `end_null_rest`) the self-motion
        # at rest: fixing all of qd_N would repeat the closure, which the dynamics keeps
        lower[p_i, 0] = upper[p_i, 0] = system.motion.embed(task.start)
        lower[p_i, n] = upper[p_i, n] = system.motion.embed(task.goal)
        for node, rest in ((0, np.r_[pd_i, qdl_i, qdr_i]), (n, pd_i)):
            lower[rest, node] = upper[rest, node] = 0.0
        control = np.full((nu, n), np.inf)
        corner = np.full((self.corners, n - 1), np.inf)
        corner_lower = np.zeros_like(corner) if self.options.contact == "rays" else -corner
        return self.pack(lower, -control, corner_lower), self.pack(upper, control, corner)

    def constraint_bounds(self, start=None, path=None, goal=None):
        """``lbg, ubg`` in stage order: the end constraints are equalities, the path
        constraints bounded by the interval model's bounds (unless given)."""
        interval = self.interval
        start = start or (np.zeros(interval.start_size),) * 2
        goal = goal or (np.zeros(interval.goal_size),) * 2
        path = path or (interval.path_lower, interval.path_upper)
        return super().constraint_bounds(start, path, goal)

    def pack(self, states, controls, corners) -> np.ndarray:
        """The vector ``w`` of states ``(nx, N + 1)``, controls ``(nu, N)`` and contact
        variables ``(corners, N - 1)`` (nodes 1..N-1)."""
        nx, nu, n = self.layout
        by_node = np.zeros((nx + nu + self.corners, n + 1))
        by_node[:nx, :] = states
        by_node[nx : nx + nu, :n] = controls
        by_node[nx + nu :, 1:n] = corners
        return self.flatten(by_node)

    def unpack(self, vector):
        """States, controls and contact variables of the vector ``w`` (`pack`)."""
        nx, nu, n = self.layout
        by_node = self.unflatten(np.asarray(vector))
        return by_node[:nx, :], by_node[nx : nx + nu, :n], by_node[nx + nu :, 1:n]


_PROBLEMS: OrderedDict = OrderedDict()
MAX_PROBLEMS = 4  # built NLPs kept alive per process, least recently used dropped first


def spatial_problem(system: SpatialSystem, options: OcpOptions) -> tuple[SpatialProblem, bool]:
    """The NLP of ``system`` and ``options``, built once per process (``(problem, warm)``; the
    transcription's problem cache, keyed by the system itself: its numbers are not parameters)."""
    return cached_problem(
        _PROBLEMS,
        (id(system), options),
        lambda: SpatialProblem(system, options),
        MAX_PROBLEMS,
        usable=lambda problem: problem.system is system,  # not another system at an old id
    )
