"""The stage-by-stage layout of the multiple-shooting NLP: where each variable and constraint is.

With ``nx`` states, ``nu`` controls and ``nz`` algebraic variables at the inner nodes (those
where the path constraints hold, ``k = 1..N-1``), the decision vector is

    w = [x_0, u_0,  x_1, u_1, z_1,  ...,  x_{N-1}, u_{N-1}, z_{N-1},  x_N]

and the constraints are, stage by stage, the defect of interval ``k`` and the constraints of
node ``k`` (the start's end constraints at ``k = 0``, the path constraints at the inner nodes),
then the goal's end constraints. Without algebraic variables (``nz = 0``) stage ``k`` is
``[x_k, u_k]``. Values "by node" are ``(nx + nu + nz, N + 1)`` arrays: column ``k`` holds
``[x_k, u_k, z_k]`` (no control at node ``N``, no algebraic variables at nodes ``0`` and ``N``:
those entries are ignored).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class Layout:
    """Sizes of the NLP's stages (see the module)."""

    nx: int
    nu: int
    nz: int
    nodes: int
    start_size: int  # end constraints of node 0
    path_size: int  # path constraints of each inner node
    goal_size: int  # end constraints of node N

    @property
    def size(self) -> int:
        """Number of decision variables."""
        return (self.nx + self.nu) * self.nodes + self.nz * (self.nodes - 1) + self.nx

    def state_offset(self, k: int) -> int:
        """Index of ``x_k``'s first entry in ``w``."""
        if k == 0:
            return 0
        return self.nx + self.nu + (k - 1) * (self.nx + self.nu + self.nz)

    def stage_row(self, k: int) -> int:
        """Index of stage ``k``'s first constraint (its defect) in ``g``."""
        if k == 0:
            return 0
        return self.nx + self.start_size + (k - 1) * (self.nx + self.path_size)

    def symbols(self) -> tuple[ca.MX, ...]:
        """``(w, states (nx, N + 1), controls (nu, N), algebraic (nz, N - 1))`` in MX, ``w``
        made of symbols only (an NLP's input)."""
        nx, nu, nz, n = self.nx, self.nu, self.nz, self.nodes
        x_last = ca.MX.sym("x_last", nx)
        if not nz:
            stages = ca.MX.sym("stages", nx + nu, n)
            states = ca.horzcat(stages[:nx, :], x_last)
            return ca.vertcat(ca.vec(stages), x_last), states, stages[nx:, :], ca.MX(0, n - 1)
        first = ca.MX.sym("stage_0", nx + nu)
        inner = ca.MX.sym("stages", nx + nu + nz, n - 1)
        states = ca.horzcat(first[:nx], inner[:nx, :], x_last)
        controls = ca.horzcat(first[nx:], inner[nx : nx + nu, :])
        variables = ca.vertcat(first, ca.vec(inner), x_last)
        return variables, states, controls, inner[nx + nu :, :]

    def flatten(self, by_node: np.ndarray) -> np.ndarray:
        """Values by node ``(nx + nu + nz, N + 1)`` to the vector ``w``."""
        nx, nu, n = self.nx, self.nu, self.nodes
        if not self.nz:
            return np.r_[by_node[:, :n].ravel(order="F"), by_node[:nx, n]]
        return np.r_[by_node[: nx + nu, 0], by_node[:, 1:n].ravel(order="F"), by_node[:nx, n]]

    def unflatten(self, vector: np.ndarray) -> np.ndarray:
        """The vector ``w`` to values by node (zeros where a node has no such variable)."""
        nx, nu, nz, n = self.nx, self.nu, self.nz, self.nodes
        size = nx + nu + nz
        by_node = np.zeros((size, n + 1))
        if not nz:
            by_node[:, :n] = vector[: size * n].reshape((size, n), order="F")
        else:
            by_node[: nx + nu, 0] = vector[: nx + nu]
            inner = vector[nx + nu : nx + nu + size * (n - 1)]
            by_node[:, 1:n] = inner.reshape((size, n - 1), order="F")
        by_node[:nx, n] = vector[self.state_offset(n) :]
        return by_node

    def constraint_bounds(self, start, path, goal) -> tuple[np.ndarray, np.ndarray]:
        """``lbg, ubg`` in stage order from ``(lower, upper)`` of the start's end constraints,
        of every inner node's path constraints and of the goal's end constraints."""
        zeros = np.zeros(self.nx)
        lower = np.r_[zeros, start[0], np.tile(np.r_[zeros, path[0]], self.nodes - 1)]
        upper = np.r_[zeros, start[1], np.tile(np.r_[zeros, path[1]], self.nodes - 1)]
        return np.r_[lower, goal[0]], np.r_[upper, goal[1]]

    def diagonal(self, state: np.ndarray, control: np.ndarray, algebraic: np.ndarray) -> ca.DM:
        """A diagonal over ``w`` of one value per state, control and algebraic variable (the
        same at every node)."""
        values = np.r_[state, control]
        inner = np.r_[state, control, algebraic]
        return ca.DM(np.r_[values, np.tile(inner, self.nodes - 1), state])
