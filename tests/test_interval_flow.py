"""The checks' re-integration (`bimanual.interval_flow`) against independent integrators.

Oracles: SciPy's DOP853 (another integrator, another method) at tolerances far below CVODES',
the closed form of a uniformly accelerated state, and the SX rate against its compiled code.
"""

from __future__ import annotations

import subprocess
import sys

import casadi as ca
import numpy as np
import pytest

from bimanual.interval_flow import FlowError, end_states, rate_function, structure_rate
from bimanual.protocols import stacked
from bimanual.solution_checks import reintegrate
from bimanual.task import Task


@pytest.fixture(scope="module")
def solution(system):
    import bimanual as bm

    return bm.solve(system, Task.between_targets(1, 3), nodes=50, compile=False)


def node_arrays(solution):
    states = np.hstack([solution.p, solution.pd, stacked(solution.tau)])
    return states, stacked(solution.taudot)[: solution.nodes], solution.t[1] - solution.t[0]


def dop853_end_states(solution) -> np.ndarray:
    """Each interval integrated by SciPy's DOP853 at rtol 1e-13, atol 1e-14, with the system's
    own ``motion`` function called from NumPy (not the flow's rate function)."""
    from scipy.integrate import solve_ivp

    states, controls, h = node_arrays(solution)
    n = solution.nodes
    motion = solution.system.functions.motion.map(n)

    def rate(_t, flat):
        x = flat.reshape(n, 12)
        pdd = np.array(motion(x[:, :3].T, x[:, 3:6].T, x[:, 6:].T)[0]).T
        return np.hstack([x[:, 3:6], pdd, controls]).ravel()

    done = solve_ivp(rate, (0.0, h), states[:-1].ravel(), method="DOP853", rtol=1e-13, atol=1e-14)
    assert done.success
    return done.y[:, -1].reshape(n, 12)


def test_end_states_agree_with_dop853_and_so_does_the_residual(solution):
    states, controls, h = node_arrays(solution)
    ends = end_states(
        structure_rate(solution.system), states[:-1], controls, h, solution.system.theta
    )
    reference = dop853_end_states(solution)
    scale = np.abs(reference).max(axis=0)  # m, m/s, N m
    assert np.all(np.abs(ends - reference) <= 1e-10 * (1 + scale))
    residual, detail = reintegrate(solution)
    assert detail == ""
    assert residual == pytest.approx(np.abs(reference - states[1:]).max(), abs=1e-10)
    assert 1e-10 < residual < 1e-6  # the RK4 transcription's own defect, resolved


def test_a_uniformly_accelerated_state_moves_as_its_closed_form(system):
    """The flow of one node under its rate over h against x(h) = x + h xdot + h^2/2 xddot when
    the rate's acceleration is held constant: here the arms' dynamics are replaced by a rate of
    constant pdd, so that p, pd and tau follow polynomials exactly."""
    x, u = ca.SX.sym("x", 12), ca.SX.sym("u", 6)
    theta = ca.SX.sym("theta", 2)
    pdd = ca.vertcat(theta[0], theta[1], 0.0)
    rate = ca.Function("constant_acceleration", [x, u, theta], [ca.vertcat(x[3:6], pdd, u)])
    start = np.arange(12, dtype=float) / 10
    control = np.array([1.0, -2.0, 0.5, 0.0, 3.0, -1.0])
    h, a = 0.3, np.array([0.7, -0.4])
    (end,) = end_states(rate, start[None, :], control[None, :], h, a)
    expected = start.copy()
    expected[:2] += h * start[3:5] + h**2 / 2 * a
    expected[2] += h * start[5]
    expected[3:5] += h * a
    expected[6:] += h * control
    assert np.allclose(end, expected, rtol=0, atol=1e-11)


def test_the_compiled_rate_integrates_as_its_sx_function(solution, tmp_path):
    """What a compiled solve's check runs: the rate as C code without derivatives
    (``casadi.external``) gives the SX function's end states."""
    rate = rate_function(solution.system)
    generator = ca.CodeGenerator("rate.c")
    generator.add(rate)
    generator.generate(f"{tmp_path}/")
    source, library = tmp_path / "rate.c", tmp_path / "rate.so"
    subprocess.run(
        ["gcc", "-O1", "-fPIC", "-shared", str(source), "-o", str(library), "-lm"], check=True
    )
    compiled = ca.external(rate.name(), str(library))
    with pytest.raises(RuntimeError, match="Derivatives cannot be calculated"):
        compiled.forward(1)  # as a library's: no derivatives
    states, controls, h = node_arrays(solution)
    theta = solution.system.theta
    from_sx = end_states(rate, states[:-1], controls, h, theta)
    from_c = end_states(compiled, states[:-1], controls, h, theta)
    assert np.allclose(from_c, from_sx, rtol=1e-14, atol=1e-14)


def test_a_rate_that_is_not_finite_is_a_flow_error():
    x, u = ca.SX.sym("x", 12), ca.SX.sym("u", 6)
    theta = ca.SX.sym("theta", 1)
    rate = ca.Function("blows_up", [x, u, theta], [ca.vertcat(x[3:6], 1 / (x[:3] - theta), u)])
    start = np.zeros((1, 12))  # 1 / (0 - 0): not finite at once
    with pytest.raises(FlowError) as error:
        end_states(rate, start, np.zeros((1, 6)), 0.1, np.zeros(1))
    assert error.value.flag.startswith("CV_")


def test_a_planar_solve_imports_no_scipy(tmp_path):
    """The command's process: its checks and measures need no SciPy (importing it took 0.37 s)."""
    code = (
        "import sys\n"
        "from bimanual.cli import main\n"
        f"status = main(['solve', '1-3', '--nodes', '20', '--no-compile', '--no-figures', "
        f"'--out', {str(tmp_path / 'run')!r}])\n"
        "print(status, sorted(m for m in sys.modules if m.split('.')[0] == 'scipy'))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split()[-2:] == ["0", "[]"], done.stdout


def test_threads_checking_at_once_get_the_residual_of_one_alone(solution):
    """Four threads re-integrating the same solution at once (CasADi runs them without
    Python's lock): each gets the residual computed alone. One integrator shared by threads
    crashed the process or gave residuals of 0.3 or infinity."""
    from concurrent.futures import ThreadPoolExecutor

    alone = reintegrate(solution)
    with ThreadPoolExecutor(4) as pool:
        results = list(pool.map(lambda _: reintegrate(solution), range(24)))
    assert all(result == alone for result in results)


def test_a_ctrl_c_while_integrating_is_raised_not_taken_for_a_failure():
    """A rate that receives SIGINT at its third evaluation (a Python callback, so that the
    signal lands while CVODES runs): `end_states` raises KeyboardInterrupt, not a FlowError."""
    code = """
import os, signal
import casadi as ca
import numpy as np
from bimanual.interval_flow import end_states

class Rate(ca.Callback):
    def __init__(self):
        ca.Callback.__init__(self)
        self.calls = 0
        self.construct("interrupted_rate", {})
    def get_n_in(self): return 3
    def get_n_out(self): return 1
    def get_sparsity_in(self, i): return ca.Sparsity.dense((12, 6, 1)[i], 1)
    def get_sparsity_out(self, i): return ca.Sparsity.dense(12, 1)
    def eval(self, args):
        self.calls += 1
        if self.calls == 3:
            os.kill(os.getpid(), signal.SIGINT)
        x, u = args[0], args[1]
        return [ca.vertcat(x[3:6], ca.DM.zeros(3), u)]

rate = Rate()
try:
    end_states(rate, np.zeros((1, 12)), np.ones((1, 6)), 0.1, np.zeros(1))
    print("returned")
except KeyboardInterrupt:
    print("interrupted")
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.stdout.strip().splitlines()[-1:] == ["interrupted"], done.stdout + done.stderr
