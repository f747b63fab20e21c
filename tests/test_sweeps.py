"""Sweeps on a real Dask LocalCluster (2 worker processes): rows, failures, resuming, the CLI.

Oracles: the friction limit of the end grips in closed form (``mu >= m g / fint``: each palm
carries ``m g / 2`` with ``fn = fint / 2``), direct `bimanual.solve` calls outside Dask, and
counts of the solves the workers actually ran.
"""

from __future__ import annotations

import contextlib
import gc
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import weakref
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from cli_helpers import interrupt_group

import bimanual as bm
from bimanual import ocp
from bimanual.cli import main
from bimanual.errors import InputError
from bimanual.sweeps.run import local_client
from bimanual.sweeps.spec import all_motions
from bimanual.sweeps.worker import solve_case

ROOT = Path(__file__).resolve().parents[1]
G = 9.81
FINT = 10.0
MASS = 0.85
MU_LIMIT = MASS * G / FINT  # 0.834: below it the palms cannot hold the handle at rest


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("worker-cache")


@pytest.fixture(scope="module")
def client(cache):
    """Two worker processes, one thread each; a task whose worker dies is retried once."""
    import dask
    import distributed  # noqa: F401 - its config defaults, before dask.config.set

    before = os.environ.get("BIMANUAL_CACHE")
    os.environ["BIMANUAL_CACHE"] = str(cache)  # the spawned workers inherit it
    try:
        with dask.config.set({"distributed.scheduler.allowed-failures": 1}):
            client, cluster = local_client(2)
    finally:
        if before is None:
            del os.environ["BIMANUAL_CACHE"]
        else:
            os.environ["BIMANUAL_CACHE"] = before
    yield client
    client.close()
    cluster.close()


def counting_runner(log: Path, crash_mu: float | None = None):
    """A case runner that logs each solve (one line per case) and can kill its worker."""

    def run(system, case, settings):
        if crash_mu is not None and case.mu == crash_mu:
            os._exit(1)  # the worker process dies mid-sweep
        with open(log, "a") as stream:
            stream.write(case.key + "\n")
        return solve_case(system, case, settings)

    return run


def solves(log: Path) -> list[str]:
    return log.read_text().split() if log.is_file() else []


MU_GRID = [0.7, 0.8, 0.9, 1.0]


@pytest.fixture(scope="module")
def friction_table(client, tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "mu"
    spec = bm.SweepSpec(motions=["1-3"], mu=MU_GRID, nodes=20, compile=False)
    log = out.parent / "solves.log"
    runner = counting_runner(log)
    table = bm.sweep(None, spec, out=out, client=client, save_cases=True, _runner=runner)
    return table, out, spec, log


def test_every_row_of_a_friction_sweep(friction_table, system):
    table, out, _, log = friction_table
    assert len(table) == 4 and sorted(solves(log)) == sorted(table["case_key"])
    for column in ("subject", "motion", "mass", "mu", "duration", "cost", "status", "message"):
        assert column in table.columns
    for column in ("objective", "solve_time_s", "radius_of_curvature_m", "fint_N.max"):
        assert column in table.columns  # summary fields, nested ones flattened
    assert list(table["mu"]) == MU_GRID
    assert set(table["subject"]) == {"default"} and set(table["motion"]) == {"1-3"}
    assert np.allclose(table["mass"], MASS) and np.allclose(table["duration"], 1.0)
    assert set(table["cost"]) == {"torque_change"}
    # the infeasible boundary of the end grips, in closed form
    for _, row in table.iterrows():
        if row["mu"] < MU_LIMIT:
            assert row["status"] == "infeasible", row["message"]
            assert "friction" in row["message"] and np.isnan(row["objective"])
        else:
            assert row["status"] == "solved", row["message"]
            assert row["min_friction_margin_N"] >= -1e-6
            assert row["fint_N.start"] == pytest.approx(FINT, abs=1e-6)
    # the same case solved directly, outside Dask and cold (the sweep's started from mu = 0.9),
    # gives the same optimum: the paths agree to about 1e-12 m, the radii only to the circle
    # fit's own tolerance (1.2e-6 apart, measured)
    direct = bm.solve(system.replace(mu=1.0), bm.Task.parse_motion("1-3"), nodes=20, compile=False)
    swept = table[table["mu"] == 1.0].iloc[0]
    assert swept["warm_start_from"] == table[table["mu"] == 0.9].iloc[0]["case_key"]
    assert swept["objective"] == pytest.approx(direct.objective, rel=1e-8)
    assert swept["radius_of_curvature_m"] == pytest.approx(
        direct.summary()["radius_of_curvature_m"], rel=1e-5
    )
    on_disk = pd.read_parquet(out / "results.parquet")
    assert sorted(on_disk["case_key"]) == sorted(table["case_key"])
    # --save-cases: a result folder per solved case, re-runnable (system.json, URDFs)
    folders = sorted((out / "cases").iterdir())
    assert [f.name for f in folders] == [
        "default_1-3_m0.85_mu0.9_T1_torque_change",
        "default_1-3_m0.85_mu1_T1_torque_change",
    ]
    saved = json.loads((folders[1] / "summary.json").read_text())
    assert saved["objective"] == pytest.approx(direct.objective, rel=1e-8)
    assert bm.BimanualSystem.from_json(folders[1] / "system.json").mu == 1.0


def test_rerun_skips_finished_cases_and_adds_only_new_ones(friction_table, client):
    table, out, spec, log = friction_table
    again = out.parent / "again.log"
    rerun = bm.sweep(None, spec, out=out, client=client, _runner=counting_runner(again))
    assert solves(again) == []  # nothing solved twice
    pd.testing.assert_frame_equal(rerun, table)
    wider = bm.SweepSpec(motions=["1-3"], mu=[*MU_GRID, 0.5], nodes=20, compile=False)
    grown = bm.sweep(None, wider, out=out, client=client, _runner=counting_runner(again))
    assert len(solves(again)) == 1 and len(grown) == 5  # only the new case ran
    assert grown.set_index("mu").loc[0.5, "status"] == "infeasible"
    with pytest.raises(InputError, match="nodes"):  # other shared settings: refused
        bm.sweep(None, bm.SweepSpec(motions=["1-3"], nodes=30), out=out, client=client)


def test_plot_sweep_draws_one_line_per_group(friction_table):
    table = friction_table[0]
    figure = bm.plot_sweep(table, y="objective", x="mu", group="motion")
    (line,) = figure.axes[0].get_lines()
    x, y = line.get_data()
    assert list(x) == MU_GRID
    assert np.isnan(y[:2]).all() and np.allclose(y[2:], table["objective"][2:])
    with pytest.raises(InputError, match="no column 'curvature'"):
        bm.plot_sweep(table, y="curvature")


def test_sweep_figure_axes_name_their_units():
    from bimanual.sweeps.figures import column_label

    assert column_label("mu") == "friction coefficient mu"
    assert column_label("fint_N.max") == "largest interaction force [N]"
    assert column_label("peak_speed_mps") == "peak speed [m/s]"  # unit from the suffix
    assert column_label("min_cop_margin_Nm") == "min cop margin [N m]"  # _Nm before _m
    assert column_label("fint_N.start") == "fint start [N]"  # parent.child by the parent
    assert column_label("iterations") == "iterations"


def test_library_plugin_puts_the_file_into_every_worker_cache(client, cache):
    from bimanual.sweeps.plugin import LibraryPlugin

    payload = b"\x7fELF not really a library"
    client.register_plugin(LibraryPlugin({"nlp_test.so": payload}), name="bimanual-test")
    workers = client.run(lambda: str(Path(os.environ["BIMANUAL_CACHE"]) / "nlp_test.so"))
    assert len(workers) == 2
    for path in workers.values():
        assert Path(path).read_bytes() == payload


def test_a_shipped_library_is_used_only_when_it_matches_its_checksum(client, cache):
    """The plugin enters an NLP in the workers' `SHIPPED` only for a library whose bytes match
    the ``.sha256`` shipped with it (`bimanual.nlp_cache.verified`, SHA-256 of the file)."""
    import hashlib

    from bimanual.sweeps.plugin import LibraryPlugin

    def shipped():
        from bimanual.sweeps.plugin import SHIPPED

        return dict(SHIPPED)

    good, bad = b"library bytes", b"other bytes"
    files = {
        "nlp_good.so": good,
        "nlp_good.so.sha256": f"{hashlib.sha256(good).hexdigest()}  nlp_good.so\n".encode(),
        "nlp_bad.so": bad,
        "nlp_bad.so.sha256": f"{hashlib.sha256(good).hexdigest()}  nlp_bad.so\n".encode(),
    }
    nlps = {"good-nlp": "nlp_good.so", "bad-nlp": "nlp_bad.so"}
    client.register_plugin(LibraryPlugin(files, nlps), name="bimanual-test-checksum")
    for entries in client.run(shipped).values():
        assert entries.get("good-nlp") == "nlp_good.so" and "bad-nlp" not in entries


def test_workers_solve_while_the_client_compiles(client, tmp_path, monkeypatch):
    """A compile that cannot end until released: rows of cases solved by the workers appear in
    the table while it is blocked. The stand-in compiler then fails (no library), so every case
    solves without compiling, the one on the client included, and the sweep is complete."""
    started, ended = tmp_path / "compiler-started", tmp_path / "compiler-ended"
    release = tmp_path / "release"
    compiler = tmp_path / "cc"
    compiler.write_text(  # waits for the release (at most 300 s, longer than the test's wait)
        "#!/bin/sh\n"
        f"touch {started}\n"
        f"for i in $(seq 3000); do [ -e {release} ] && break; sleep 0.1; done\n"
        f"touch {ended}\n"
        "exit 1\n"
    )
    compiler.chmod(0o755)
    monkeypatch.setenv("CC", str(compiler))
    monkeypatch.setenv("BIMANUAL_CACHE", str(tmp_path / "client-cache"))
    motions = ["1-3", "3-1", "2-3", "3-2"]
    spec = bm.SweepSpec(motions=motions, nodes=20, compile=True)
    results = tmp_path / "out" / "results.parquet"
    outcome: dict = {}

    def run() -> None:
        try:
            outcome["table"] = bm.sweep(None, spec, out=tmp_path / "out", client=client)
        except BaseException as error:  # noqa: BLE001 - reported by the test below
            outcome["error"] = error

    sweeping = threading.Thread(target=run)
    sweeping.start()
    try:
        deadline = time.monotonic() + 120
        while not started.exists() and time.monotonic() < deadline and sweeping.is_alive():
            time.sleep(0.1)
        assert started.exists(), f"the compiler never ran: {outcome}"
        rows = pd.DataFrame()
        while time.monotonic() < deadline and len(rows) < len(motions) - 1:
            if results.is_file():
                rows = pd.read_parquet(results)
            time.sleep(0.2)
        # the compile is still under way here: the workers' cases came without it
        assert len(rows) == len(motions) - 1 and not ended.exists()
        assert set(rows["status"]) == {"solved"} and not rows["compiled"].any()
    finally:
        release.touch()
        sweeping.join(timeout=120)
    assert "error" not in outcome, outcome.get("error")
    table = outcome["table"]
    assert list(table["motion"]) == motions and set(table["status"]) == {"solved"}
    assert not table["compiled"].any()  # no library came of the failed compile


def test_a_dead_worker_leaves_its_cases_lost_and_the_sweep_complete(client, tmp_path):
    spec = bm.SweepSpec(motions=["1-3"], mu=[0.6, 0.7, 1.0], nodes=20, compile=False)
    log = tmp_path / "solves.log"
    runner = counting_runner(log, crash_mu=1.0)
    table = bm.sweep(None, spec, out=tmp_path / "out", client=client, _runner=runner)
    assert list(table["status"]) == ["infeasible", "infeasible", "lost"]
    assert "worker" in table["message"].iloc[2]
    assert len(pd.read_parquet(tmp_path / "out" / "results.parquet")) == 3
    retry = tmp_path / "retry.log"  # a re-run solves the lost case again, and only that one
    table = bm.sweep(
        None, spec, out=tmp_path / "out", client=client, _runner=counting_runner(retry)
    )
    assert list(table["status"]) == ["infeasible", "infeasible", "solved"]
    assert len(solves(retry)) == 1


def test_a_task_that_raises_is_an_error_row_not_a_lost_worker(client, tmp_path):
    """An exception other than a dead worker is the case's ``error`` row, naming it, and is
    not run a second time."""
    spec = bm.SweepSpec(motions=["1-3"], mu=[0.6, 1.0], nodes=20, compile=False)
    log = tmp_path / "solves.log"

    def runner(system, case, settings):
        with open(log, "a") as stream:
            stream.write(case.key + "\n")
        if case.mu == 1.0:
            raise RuntimeError("a bug in the runner")
        return solve_case(system, case, settings)

    table = bm.sweep(None, spec, out=tmp_path / "out", client=client, _runner=runner)
    assert list(table["status"]) == ["infeasible", "error"]
    assert "RuntimeError: a bug in the runner" in table["message"].iloc[1]
    assert len(solves(log)) == 2


def test_spec_file_defaults_and_all_motions(tmp_path):
    (tmp_path / "spec.toml").write_text('[grid]\nmotion = ["all"]\nsubject = ["s/*.toml"]\n')
    (tmp_path / "s").mkdir()
    (tmp_path / "s" / "tall.toml").write_text("height_m = 1.9\nmass_kg = 85.0\n")
    spec = bm.SweepSpec.from_toml(tmp_path / "spec.toml")
    assert spec.nodes == 100 and spec.costs == ("torque_change",)
    assert len(spec.motions) == 12 == len(set(all_motions()))
    assert {m.split("-")[0] for m in spec.motions} == {"1", "2", "3", "4"}
    assert spec.subject_files() == [tmp_path / "s" / "tall.toml"]  # relative to the spec file
    assert spec.system_path() is None
    (tmp_path / "spec.toml").write_text('system = "out/system.json"\n')
    assert (
        bm.SweepSpec.from_toml(tmp_path / "spec.toml").system_path() == tmp_path / "out/system.json"
    )
    cases = spec.cases(["tall"], MASS, 1.0)
    assert len(cases) == 12 and {c.mass for c in cases} == {MASS}


@pytest.mark.parametrize(
    "text, message",
    [
        ("nodez = 20\n", "unknown key"),
        ("[grid]\nfriction = [1.0]\n", "unknown key"),
        ("[grid]\nmu = []\n", "empty"),
        ('[grid]\nsubject = ["broken.toml"]\n', "broken.toml"),
        ('[grid]\nmotion = ["1-5"]\n', "1-5"),
    ],
)
def test_bad_specs_exit_2_naming_the_input(tmp_path, capsys, text, message):
    (tmp_path / "broken.toml").write_text("height_m = = 1.8\n")
    (tmp_path / "spec.toml").write_text(text)
    code = main(["sweep", str(tmp_path / "spec.toml"), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and message in err and "Traceback" not in err


def test_cli_sweep_killed_then_resumed(tmp_path):
    """A sweep killed mid-way keeps its finished rows; the re-run solves only the rest."""
    (tmp_path / "spec.toml").write_text(
        'nodes = 20\ncompile = false\n[grid]\nmotion = ["1-3", "3-1", "2-3"]\nmu = [0.5, 1.0]\n'
    )
    command = [sys.executable, "-m", "bimanual.cli", "sweep", "spec.toml", "--out", "out"]
    results = tmp_path / "out" / "results.parquet"
    process = subprocess.Popen(
        command,
        cwd=tmp_path,
        start_new_session=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and process.poll() is None:
        try:  # the table is replaced (renamed) while it is read: read it again then
            if results.is_file() and len(pd.read_parquet(results)) >= 2:
                break
        except OSError:
            pass
        time.sleep(0.2)
    os.killpg(process.pid, signal.SIGKILL)  # the sweep and its workers, all at once
    process.wait()
    before = pd.read_parquet(results).set_index("case_key")
    assert 2 <= len(before) <= 6
    done = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=180)
    assert done.returncode == 0, done.stderr
    assert "6 cases (3 infeasible, 3 solved), 0 ran compiled" in done.stdout
    after = pd.read_parquet(results).set_index("case_key")
    assert len(after) == 6
    # the rows finished before the kill were kept as they were, not solved again
    pd.testing.assert_series_equal(
        after.loc[before.index, "wall_time_s"], before["wall_time_s"], check_exact=True
    )


def test_built_problems_are_bounded_and_shared_by_a_structure(system, monkeypatch):
    monkeypatch.setattr(ocp, "MAX_PROBLEMS", 2)
    monkeypatch.setattr(ocp, "_PROBLEMS", ocp.OrderedDict())
    weights = {"torque_change": 1.0}

    def options(nodes: int) -> ocp.OcpOptions:
        return ocp.OcpOptions(nodes=nodes, compile=False, substeps=1)

    systems = [system.replace(mu=mu) for mu in (0.9, 1.0, 1.1)]
    third = weakref.ref(systems[2])
    warm = [ocp.shooting_problem(each, weights, options(10))[1] for each in systems]
    assert warm == [False, True, True] and len(ocp._PROBLEMS) == 1  # one structure, one NLP
    for nodes in (11, 12):
        ocp.shooting_problem(systems[0], weights, options(nodes))
    assert len(ocp._PROBLEMS) == 2
    assert ocp.shooting_problem(systems[1], weights, options(12))[1]  # the newest is kept
    assert not ocp.shooting_problem(systems[1], weights, options(10))[1]  # the oldest was dropped
    del systems
    gc.collect()
    assert third() is None  # a system solved on another's NLP is not kept alive by it


def test_a_subject_system_is_rebuilt_from_its_recipe_with_the_same_structure(tmp_path):
    """A subject's URDF files are temporary: the recipe carries their text, and the system a
    worker rebuilds from it has the subject's numbers and the structure (one library)."""
    from bimanual.sweeps.worker import build_system, system_recipe

    subject = bm.Subject(name="short", height_m=1.6, mass_kg=60.0)
    system = bm.BimanualSystem.from_subject(subject)
    assert not system.arms["left"].urdf.exists()  # the temporary folder is gone
    rebuilt = build_system(system_recipe(system), 1.95, 0.7)
    assert rebuilt.structure_key == system.structure_key
    assert np.allclose(rebuilt.arms["left"].theta_values, system.arms["left"].theta_values)
    assert rebuilt.handle.mass == 1.95 and rebuilt.mu == 0.7


# -- the input floor: spec, --out, scheduler, Ctrl-C, two sweeps at once ------------------------


def cli_process(*args, cwd, prefix=()) -> subprocess.Popen:
    """``python -m bimanual.cli ARGS`` of this checkout in a process (and session) of its own."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "BIMANUAL_BACKGROUND_COMPILE": "0"}
    return subprocess.Popen(
        [*prefix, sys.executable, "-m", "bimanual.cli", *map(str, args)],
        cwd=cwd,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def one_error_line(err: str, *names: str) -> None:
    """``err`` is one line ``bimanual: error: ...`` naming each of ``names``, no traceback."""
    assert err.count("\n") == 1 and err.startswith("bimanual: error: "), err
    assert "Traceback" not in err and all(name in err for name in names), err


def tree(folder: Path) -> list[tuple[str, int, int]]:
    """Every entry under ``folder`` (itself included) with its size and mtime: unchanged when
    nothing was written."""
    if not folder.exists():
        return []
    entries = [folder, *sorted(folder.rglob("*"))]
    return [(str(p), p.stat().st_size, p.stat().st_mtime_ns) for p in entries]


def test_two_sweeps_into_one_folder_lose_no_rows(client, tmp_path, capsys):
    """A second sweep into the folder of a running one is refused at once (exit 2, one line
    naming the folder and the first one's pid) and writes nothing; every row of the first is
    in the table, and once it has ended the folder takes the second sweep's rows beside them.
    (Before the lock both ran, each rewrote the table from its own rows and one's were lost.)"""
    out, release = tmp_path / "out", tmp_path / "release"

    def held_until_released(system, case, settings):  # the first sweep is mid-way meanwhile
        while not release.exists():
            time.sleep(0.05)
        return solve_case(system, case, settings)

    first = bm.SweepSpec(motions=["1-3"], mu=[0.6, 0.7], nodes=20, compile=False)
    outcome: dict = {}

    def run_first() -> None:
        try:
            outcome["table"] = bm.sweep(
                None, first, out=out, client=client, _runner=held_until_released
            )
        except BaseException as error:  # noqa: BLE001 - reported below
            outcome["error"] = error

    sweeping = threading.Thread(target=run_first)
    sweeping.start()
    safety = threading.Timer(60, release.touch)  # without the lock the second run waits for it
    safety.start()
    try:
        deadline = time.monotonic() + 30
        while not (out / "sweep.json").exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        (tmp_path / "second.toml").write_text("nodes = 20\ncompile = false\n[grid]\nmu = [0.5]\n")
        before = tree(out)
        command = ["sweep", tmp_path / "second.toml", "--out", out]
        started = time.monotonic()
        code = main([*map(str, command), "--scheduler", client.scheduler.address])
        refused_after = time.monotonic() - started
        err = capsys.readouterr().err
        assert code == 2, err
        one_error_line(err, f"--out {out} is in use by another sweep (pid {os.getpid()})")
        assert refused_after < 10 and tree(out) == before
    finally:
        release.touch()
        safety.cancel()
        sweeping.join(timeout=120)
    assert "error" not in outcome, outcome.get("error")
    assert list(outcome["table"]["mu"]) == [0.6, 0.7]
    code = main([*map(str, command), "--scheduler", client.scheduler.address])  # now it may
    assert code == 0, capsys.readouterr().err
    rows = pd.read_parquet(out / "results.parquet")
    assert sorted(rows["mu"]) == [0.5, 0.6, 0.7] and len(set(rows["case_key"])) == 3


def test_a_huge_grid_is_refused_at_once_with_its_count(tmp_path, capsys):
    """12 motions x 1000 mu x 84 durations = 1,008,000 cases, more than MAX_CASES: exit 2 in
    well under a second, naming the count, nothing created. The count comes from the axes'
    lengths: a grid of 1.2 x 10^10 cases (it could not be expanded in memory) is refused as
    fast."""
    mu = [round(0.5 + 0.001 * i, 4) for i in range(1000)]
    durations = [round(0.5 + 0.01 * i, 3) for i in range(84)]
    spec = tmp_path / "huge.toml"
    spec.write_text(f'nodes = 10\n[grid]\nmotion = ["all"]\nmu = {mu}\nduration = {durations}\n')
    started = time.monotonic()
    with pytest.raises(InputError, match="1,008,000 cases"):
        bm.SweepSpec.from_toml(spec)
    masses = [round(0.1 + 0.001 * i, 4) for i in range(1000)]
    durations = [round(0.5 + 0.05 * i, 3) for i in range(1000)]
    with pytest.raises(InputError, match="12,000,000,000 cases"):
        bm.SweepSpec(motions="all", masses=masses, mu=mu, durations=durations)
    assert time.monotonic() - started < 5
    code = main(["sweep", str(spec), "--out", str(tmp_path / "out")])
    one_error_line(capsys.readouterr().err, "1,008,000 cases", "100,000")
    assert code == 2 and time.monotonic() - started < 5 and not (tmp_path / "out").exists()
    from bimanual.sweeps.spec import MAX_CASES  # the limit the message states

    assert MAX_CASES == 100_000


@pytest.mark.parametrize(
    "text, names",
    [
        (b"\x00\x9f\x92\x96 not text \xff", ["spec.toml", "not a TOML text file"]),
        (b"fint = [1.0, 2.0]\n", ["fint"]),
        (b"fint = 1e9\n", ["fint", "5000"]),
        (b"compile = 1\n", ["compile"]),
        (b"system = 5\n", ["system"]),
        (b"[grid]\nmotion = 13\n", ["motion"]),
        (b"[grid]\ncost = 5\n", ["cost"]),
        (b"[grid]\nmu = [20.0]\n", ["mu", "[0, 10]"]),
        (b"[grid]\nduration = [1e6]\n", ["duration", "60"]),
        (b"[grid]\nmu = [1.0, 1.0]\n", ["mu", "twice"]),
    ],
)
def test_a_spec_of_wrong_types_or_ranges_is_one_line(tmp_path, capsys, text, names):
    """A binary file, a value of the wrong type, out of its range or given twice: exit 2 with
    one line naming the field, before any work (the folder is not created)."""
    (tmp_path / "spec.toml").write_bytes(text)
    code = main(["sweep", str(tmp_path / "spec.toml"), "--out", str(tmp_path / "out")])
    one_error_line(capsys.readouterr().err, *names)
    assert code == 2 and not (tmp_path / "out").exists()


def test_a_bad_out_folder_is_one_line_and_nothing_is_written(tmp_path, capsys):
    """``--out`` a file, someone else's folder, a sweep folder whose table or sweep.json cannot
    be read: exit 2 with one line naming the file (and how to recover), before any work, and
    nothing written anywhere."""
    from bimanual.output import MARKER

    spec = tmp_path / "spec.toml"
    spec.write_text("nodes = 10\ncompile = false\n[grid]\nmu = [0.5]\n")  # infeasible: quick
    record = json.dumps({"settings": {"nodes": 10}, "grids": []})
    folders = {
        "a-file": None,
        "foreign": {"notes.txt": "mine"},
        "bad-table": {MARKER: "", "sweep.json": record, "results.parquet": "not parquet"},
        "bad-record": {MARKER: "", "sweep.json": '{"settings": {'},
        "record-not-a-table": {MARKER: "", "sweep.json": "[1, 2]"},
    }
    expected = {
        "a-file": ["is an existing file, not a folder"],
        "foreign": ["was not written by bimanual"],
        "bad-table": ["results.parquet is not a readable results table", "move it aside"],
        "bad-record": ["sweep.json is not a sweep record", "delete it"],
        "record-not-a-table": ["sweep.json is not a sweep record"],
    }
    (tmp_path / "a-file").write_text("a file\n")
    for name, files in folders.items():
        for file, content in (files or {}).items():
            (tmp_path / name).mkdir(exist_ok=True)
            (tmp_path / name / file).write_text(content)
    before = tree(tmp_path)
    for name, words in expected.items():
        code = main(["sweep", str(spec), "--out", str(tmp_path / name)])
        one_error_line(capsys.readouterr().err, f"--out {tmp_path / name}", *words)
        assert code == 2
    assert tree(tmp_path) == before


def test_out_under_a_read_only_folder_is_one_line(tmp_path):
    """A process that cannot write the parent folder (root without CAP_DAC_OVERRIDE, which
    `setpriv` drops, as any other user): exit 2, one line, nothing written."""
    prefix: tuple[str, ...] = ()
    if os.geteuid() == 0:
        if not shutil.which("setpriv"):
            pytest.skip("root can write a read-only folder, and setpriv is missing")
        prefix = ("setpriv", "--bounding-set", "-dac_override,-dac_read_search")
    (tmp_path / "spec.toml").write_text("nodes = 10\n[grid]\nmu = [0.5]\n")
    (tmp_path / "locked").mkdir()
    (tmp_path / "locked").chmod(0o555)
    try:
        process = cli_process(
            "sweep", "spec.toml", "--out", "locked/out", cwd=tmp_path, prefix=prefix
        )
        _, err = process.communicate(timeout=60)
        assert process.returncode == 2, err
        one_error_line(err, "--out locked/out", "is not writable")
        assert list((tmp_path / "locked").iterdir()) == []
    finally:
        (tmp_path / "locked").chmod(0o755)


class _Listener(threading.Thread):
    """A TCP server on 127.0.0.1 that is not Dask: it sends ``reply`` to each connection (or,
    given None, never says a word), and keeps the connection open."""

    def __init__(self, reply: bytes | None):
        super().__init__(daemon=True)
        self.reply, self.connections = reply, []
        self.server = socket.create_server(("127.0.0.1", 0))
        self.address = f"tcp://127.0.0.1:{self.server.getsockname()[1]}"

    def run(self) -> None:
        with contextlib.suppress(OSError):
            while True:
                connection, _ = self.server.accept()
                self.connections.append(connection)
                if self.reply is not None:
                    connection.sendall(self.reply)

    def close(self) -> None:
        for connection in [*self.connections, self.server]:
            connection.close()


def test_a_bad_scheduler_address_is_one_line_in_seconds(tmp_path):
    """Nothing listens there, a server that sends garbage (Dask's deserialiser asked for
    exabytes), one that never answers (Dask's own timeout does not cover the handshake: it
    hung for ever), a malformed address: each is exit 2 with one line, no traceback (no
    ``Client.__del__``), within `CONNECT_TIMEOUT_S` + the start of the command (15 s)."""
    from bimanual.sweeps.cluster import CONNECT_TIMEOUT_S

    (tmp_path / "spec.toml").write_text("nodes = 10\n")
    free = socket.create_server(("127.0.0.1", 0))
    nothing = f"tcp://127.0.0.1:{free.getsockname()[1]}"
    free.close()
    garbage = _Listener(b"\xff" * 64 + b"HTTP/1.0 200 OK\r\n\r\nhello" * 20)
    silent = _Listener(None)
    addresses = {
        nothing: "nothing listens there",
        garbage.address: "not a Dask scheduler",
        silent.address: f"no Dask scheduler answers within {CONNECT_TIMEOUT_S:g} s",
        "tcp://127.0.0.1:notaport": "not an address tcp://HOST:PORT",
        "tcp://": "not an address tcp://HOST:PORT",
    }
    for server in (garbage, silent):
        server.start()
    processes: dict[str, subprocess.Popen] = {}
    try:
        processes = {  # all at once: the slowest waits CONNECT_TIMEOUT_S
            address: cli_process(
                "sweep", "spec.toml", "--out", f"out{i}", "--scheduler", address, cwd=tmp_path
            )
            for i, address in enumerate(addresses)
        }
        started = time.monotonic()
        for address, process in processes.items():
            _, err = process.communicate(timeout=60)
            assert process.returncode == 2, err
            one_error_line(err, f"--scheduler {address}: {addresses[address]}")
        # five commands started together on a shared machine: each took under 15 s
        assert time.monotonic() - started < 15 and CONNECT_TIMEOUT_S <= 10
    finally:
        for server in (garbage, silent):
            server.close()
        for process in processes.values():
            if process.poll() is None:  # one that hung: it and its children
                os.killpg(process.pid, signal.SIGKILL)
                process.wait()
    assert not list(tmp_path.glob("out*"))


def test_a_scheduler_address_takes_a_scheduler_and_no_worker(client, tmp_path, cli):
    """The check before the client accepts a real scheduler (the sweep runs on it) and refuses
    the address of one of its workers, naming what answers there."""
    (tmp_path / "spec.toml").write_text("nodes = 20\ncompile = false\n[grid]\nmu = [0.5]\n")
    done = cli(
        "sweep", "spec.toml", "--out", "out", "--scheduler", client.scheduler.address, cwd=tmp_path
    )
    assert done.returncode == 0 and "1 cases (1 infeasible)" in done.stdout, done.stderr
    worker = next(iter(client.scheduler_info()["workers"]))
    refused = cli("sweep", "spec.toml", "--out", "out2", "--scheduler", worker, cwd=tmp_path)
    assert refused.returncode == 2
    one_error_line(refused.stderr, f"--scheduler {worker}", "a Dask Worker answers there")


def test_ctrl_c_on_a_sweep_is_one_line_and_exit_130(tmp_path):
    """SIGINT to the process group, as a terminal's Ctrl-C, once a row is in: exit 130 and one
    line saying where the finished cases are; the workers (SIGINT blocked) print nothing
    (before: about 35-80 lines of their tracebacks). The finished rows stay for a re-run."""
    # 24 infeasible rows, then 48 solves at N = 60 that take many seconds more even on a quick
    # machine and warm-started (with 24 solves at N = 40 the rest could end before the signal
    # came); a Ctrl-C while the cluster closes after the last case is exit 130 too
    (tmp_path / "spec.toml").write_text(
        'nodes = 60\ncompile = false\n[grid]\nmotion = ["all"]\nmu = [0.5, 1.0, 1.5]\n'
        "duration = [1.0, 1.2]\n"
    )
    results = tmp_path / "out" / "results.parquet"
    process = cli_process("sweep", "spec.toml", "--out", "out", cwd=tmp_path)
    try:
        deadline = time.monotonic() + 120
        while not results.is_file() and time.monotonic() < deadline and process.poll() is None:
            time.sleep(0.1)
        assert results.is_file(), process.stderr.read() if process.poll() is not None else ""
    finally:
        err = interrupt_group(process)
    assert process.returncode == 130, err
    assert err == "bimanual: interrupted; finished cases are in out/, re-run to resume\n", err
    assert 1 <= len(pd.read_parquet(results)) < 72


TIMES = ("wall_time_s", "solve_time_s", "build_time_s", "options.cold_build_time_s")


def test_warm_starts_give_the_cold_optima_and_the_same_rows_on_one_or_two_workers(client, tmp_path):
    """Oracles: the same sweep with every case solved cold (``warm_start=False``), and the same
    sweep on a cluster of one worker. The warm-started cases reach the cold objectives (1e-8)
    in fewer iterations; the rows on one and two workers are the same but for the times (and
    whether a worker had built the NLP before)."""
    spec = bm.SweepSpec(motions=["1-3", "2-4"], mu=[1.0, 1.2], fint=25.0, nodes=20, compile=False)
    warm = bm.sweep(None, spec, out=tmp_path / "warm", client=client)
    cold = bm.sweep(None, spec, out=tmp_path / "cold", client=client, warm_start=False)
    alone = bm.sweep(None, spec, out=tmp_path / "alone", workers=1)
    assert list(warm["status"]) == ["solved"] * 4 == list(cold["status"])
    np.testing.assert_allclose(warm["objective"], cold["objective"], rtol=1e-8)
    assert warm["iterations"].sum() < 0.7 * cold["iterations"].sum()
    keys = list(warm["case_key"])  # grid order: each motion's first case cold, the next warm
    assert list(warm["warm_start_from"]) == ["", keys[0], "", keys[2]]
    assert set(warm["options.warm_start"]) == {"cold", "primal-dual"}
    assert set(cold["warm_start_from"]) == {""} and set(cold["options.warm_start"]) == {"cold"}
    same = [c for c in warm.columns if c not in TIMES and c != "options.warm_build"]
    pd.testing.assert_frame_equal(warm[same], alone[same])
    recorded = json.loads((tmp_path / "cold" / "sweep.json").read_text())
    assert recorded["warm_start"] is False


def test_a_resumed_sweep_runs_the_chunks_of_a_fresh_one_without_its_finished_cases():
    """The chunks (each one's warm starts) are cut from all the spec's cases, then the
    finished ones left out: 40 cases, 30 of one motion and 10 of another, make chunks of
    40 / 8 = 5 within each motion, whatever an earlier run finished."""
    from types import SimpleNamespace

    from bimanual.sweeps.run import _chunks

    def case(i):
        return SimpleNamespace(key=f"c{i}", motion="1-3" if i < 30 else "2-3", cost="tc")

    cases = [case(i) for i in range(40)]
    keys = [[c.key for c in chunk] for chunk in _chunks(cases, set())]
    assert keys == [[f"c{i}" for i in range(j, j + 5)] for j in range(0, 40, 5)]
    resumed = [[c.key for c in chunk] for chunk in _chunks(cases, {"c0", "c1", "c7", *keys[2]})]
    assert resumed == [["c2", "c3", "c4"], ["c5", "c6", "c8", "c9"], *keys[3:]]


def _ctrl_c_in_a_dask_wait(client, caplog) -> tuple[list[str], bool]:
    """SIGINT to this process while it waits in a Dask call (``future.result()``) whose
    coroutine has not started: the client's event loop is kept busy for 0.4 s meanwhile, as a
    loop is between its callbacks. Returns the log records of the loop and whether the call
    raised `KeyboardInterrupt`."""
    future = client.submit(int, 7, pure=False)
    assert future.result() == 7
    caplog.clear()
    client.loop.add_callback(time.sleep, 0.4)
    threading.Timer(0.1, os.kill, (os.getpid(), signal.SIGINT)).start()
    raised = False
    try:
        with caplog.at_level("ERROR"):
            assert future.result() == 7
    except KeyboardInterrupt:
        raised = True
    time.sleep(0.6)  # the loop has run its callbacks
    return [r.getMessage() + (r.exc_text or "") for r in caplog.records], raised


def test_a_ctrl_c_in_a_dask_wait_is_deferred_to_the_next_poll(client, caplog):
    """Under ``watch_sigint(defer=True)`` (a sweep's and a scorecard's waits) a Ctrl-C that
    comes in the middle of a Dask call is recorded, the call completes, the loop logs nothing,
    and `wait_polling` raises `KeyboardInterrupt` at its next poll."""
    from bimanual.interrupts import watch_sigint
    from bimanual.sweeps.cluster import wait_polling

    before = signal.getsignal(signal.SIGINT)
    with watch_sigint(defer=True) as stop:
        records, raised = _ctrl_c_in_a_dask_wait(client, caplog)
        assert stop() and not raised and records == []
    with watch_sigint(defer=True) as stop:  # a Ctrl-C 0.3 s into the wait for a 5 s task
        slow = client.submit(time.sleep, 5, pure=False)
        threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGINT)).start()
        started = time.monotonic()
        with pytest.raises(KeyboardInterrupt):
            wait_polling(slow, stop)
        assert 0.3 <= time.monotonic() - started < 1.0 and not slow.done()
        slow.cancel()
    assert signal.getsignal(signal.SIGINT) is before


def test_the_dask_race_that_the_deferral_avoids(client, caplog):
    """The control of the test above: without the deferral the same Ctrl-C raises in the call
    and the loop logs a ``NameError`` traceback from ``distributed.utils.sync``'s ``cancel``
    (distributed 2026.11; the traceback that CI saw once on ``bimanual sweep``)."""
    records, raised = _ctrl_c_in_a_dask_wait(client, caplog)
    assert raised
    if not any("NameError" in record for record in records):
        pytest.skip("this distributed no longer logs the race: the deferral is a safeguard only")
    assert any("Exception in callback" in record for record in records), records
