"""The scorecard (bimanual.scorecards): each finding's rule on hand-made traces whose answer is
known, the variants and their spec, and the command line in a process of its own."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys

import numpy as np
import pytest

import bimanual as bm
from bimanual.scorecards import findings as fd
from bimanual.scorecards.findings import Trace
from bimanual.scorecards.variants import PAPER, Variant, read_spec, variants_from

N = 41
S = np.linspace(0.0, 1.0, N)


def trace(
    motion="1-3", xy=None, speed=None, fint=None, dominance=None, shear=None, resultant=None
) -> Trace:
    """A trace with the given arrays, the others bland (straight path, constant forces)."""
    xy = np.column_stack([S, 0 * S]) if xy is None else xy
    fint = np.full(N, 10.0) if fint is None else np.asarray(fint, float)
    dominance = np.zeros(N) if dominance is None else dominance
    shear = np.zeros(N) if shear is None else shear
    return Trace(
        motion=motion,
        t=S.copy(),
        xy=xy,
        speed=np.sin(np.pi * S) if speed is None else speed,
        fint=fint,
        fn_left=(fint + dominance) / 2,
        fn_right=(fint - dominance) / 2,
        ft_left=shear / 2,
        ft_right=-shear / 2,
        resultant=np.full(N, 8.33) if resultant is None else resultant,
    )


def arc(radius: float, counter_clockwise: bool, sweep: float = 0.6) -> np.ndarray:
    """Points of an exact circular arc of ``radius``, turning CCW or CW."""
    angles = np.linspace(0.0, sweep, N)
    sign = 1.0 if counter_clockwise else -1.0
    return np.column_stack([radius * np.sin(angles), sign * radius * (1 - np.cos(angles))])


# -- radius (Table 1) ----------------------------------------------------------------------------


@pytest.mark.parametrize("motion", ["4-1", "3-2"])
def test_an_exact_counter_clockwise_arc_holds_for_a_positive_table1_radius(motion):
    outcome = fd._table1(motion)({motion: trace(motion, xy=arc(0.5, True))})
    assert outcome.model_value == pytest.approx(0.5, rel=1e-9)
    assert outcome.holds


def test_the_wrong_sign_a_radius_out_of_range_and_a_straight_path_do_not_hold():
    rule = fd._table1("2-3")  # Table 1: negative, S1-S4 |r| 0.45-0.53 m
    assert fd._table1("2-3")({"2-3": trace("2-3", xy=arc(0.5, False))}).holds
    assert not rule({"2-3": trace("2-3", xy=arc(0.5, True))}).holds
    wide = rule({"2-3": trace("2-3", xy=arc(2.0, False))})  # above 1.5 x 0.53 m
    assert wide.model_value == pytest.approx(-2.0, rel=1e-9) and not wide.holds
    assert 0.5 * 0.45 <= 0.23 and not rule({"2-3": trace("2-3", xy=arc(0.2, False))}).holds
    straight = rule({"2-3": trace("2-3")})
    assert straight.model_value == math.inf and not straight.holds


# -- paths -----------------------------------------------------------------------------------


def _twelve(deviations: dict[str, float]) -> dict[str, Trace]:
    """Twelve motions whose paths bow by the given deviation [m] (default 0.01 m)."""
    out = {}
    for motion in (
        "1-2",
        "1-3",
        "1-4",
        "2-1",
        "2-3",
        "2-4",
        "3-1",
        "3-2",
        "3-4",
        "4-1",
        "4-2",
        "4-3",
    ):
        bow = deviations.get(motion, 0.01)
        out[motion] = trace(motion, xy=np.column_stack([S, 4 * bow * S * (1 - S)]))
    return out


def test_straightest_and_sagittal_spread_are_ratios_of_path_deviations():
    traces = _twelve({"1-3": 0.001, "2-4": 0.002, "1-4": 0.003, "4-1": 0.001})
    straightest = fd.straightest_is_13(traces)
    assert straightest.model_value == pytest.approx(0.5) and straightest.holds
    assert "2-4" in straightest.detail
    spread = fd.sagittal_below_frontal(traces)
    assert spread.model_value == pytest.approx(0.2) and spread.holds
    assert not fd.straightest_is_13(_twelve({"1-3": 0.02})).holds


# -- forces ------------------------------------------------------------------------------------


def test_speed_fint_correlation_is_exactly_plus_or_minus_one():
    traces = _twelve({})
    for t in traces.values():
        t.fint = 10 + 2 * t.speed
    outcome = fd.fint_speed_correlation_min(traces)
    assert outcome.model_value == pytest.approx(1.0) and outcome.holds
    traces["2-3"].fint = 10 - 2 * traces["2-3"].speed
    outcome = fd.fint_speed_correlation_min(traces)
    assert outcome.model_value == pytest.approx(-1.0) and not outcome.holds
    assert "2-3" in outcome.detail


def test_a_constant_fint_has_no_correlation_and_does_not_hold():
    outcome = fd.fint_speed_correlation_min(_twelve({}))
    assert math.isnan(outcome.model_value) and not outcome.holds


def test_fint_shapes_of_the_sagittal_motions():
    late = 10 + np.sin(np.pi * S**3)  # peak at s = 0.79
    early = 10 + np.sin(np.pi * S**0.5)  # peak at s = 0.25
    assert fd.fint_rises_41({"4-1": trace("4-1", fint=late)}).holds
    assert not fd.fint_rises_41({"4-1": trace("4-1", fint=early)}).holds
    outcome = fd.fint_rises_then_falls_14({"1-4": trace("1-4", fint=early)})
    assert outcome.model_value == pytest.approx(0.25, abs=0.02) and outcome.holds
    assert not fd.fint_rises_then_falls_14({"1-4": trace("1-4", fint=late)}).holds
    flat = 10 - 0.01 * np.sin(np.pi * S)  # never above the start: no rise
    assert not fd.fint_rises_41({"4-1": trace("4-1", fint=flat)}).holds


def test_fint_higher_near_the_body_is_a_negative_correlation_with_y():
    near_far = np.column_stack([0 * S, 0.35 + 0.2 * S])
    traces = {
        "1-4": trace("1-4", xy=near_far, fint=20 - 10 * near_far[:, 1]),
        "4-1": trace("4-1", xy=near_far[::-1], fint=20 - 10 * near_far[::-1, 1]),
    }
    outcome = fd.fint_higher_near_body(traces)
    assert outcome.model_value == pytest.approx(-1.0) and outcome.holds
    for t in traces.values():
        t.fint = 10 + 10 * t.xy[:, 1]
    assert not fd.fint_higher_near_body(traces).holds


def test_shear_ratio_left_palm_first_grip_load_and_heavy_handle():
    traces = {
        "1-3": trace("1-3", shear=np.full(N, 0.3)),
        "2-3": trace("2-3", shear=np.full(N, 0.6)),
    }
    shear = fd.shear_ratio_max(traces)
    assert shear.model_value == pytest.approx(0.06) and not shear.holds and "2-3" in shear.detail
    assert fd.shear_ratio_max({"1-3": traces["1-3"]}).holds  # 0.03 < 0.05
    pushing = {"1-3": trace("1-3", dominance=np.cos(np.pi * S))}
    outcome = fd.left_palm_first_13(pushing)
    assert outcome.holds and outcome.model_value > 0.6
    assert not fd.left_palm_first_13({"1-3": trace("1-3", dominance=-np.cos(np.pi * S))}).holds
    ratio = fd.grip_load_ratio(
        {"2-3": trace("2-3", fint=np.full(N, 10.0), resultant=np.full(N, 10.0))}
    )
    assert ratio.model_value == pytest.approx(1.0) and ratio.holds
    assert not fd.grip_load_ratio({"2-3": trace("2-3", fint=np.full(N, 40.0))}).holds
    heavy = {
        f"{m}@{h}": trace(m, fint=np.full(N, f))
        for m in fd.HEAVY_MOTIONS
        for h, f in (("light", 10.0), ("heavy", 23.0))
    }
    assert fd.heavy_raises_fint(heavy).model_value == pytest.approx(13.0)


def test_a_finding_whose_motion_is_missing_is_nan_and_does_not_hold():
    for finding in fd.FINDINGS:
        outcome, status, message = finding.evaluate({})
        assert math.isnan(outcome.model_value) and not outcome.holds
        assert status == "missing" and message.startswith("not solved")


# -- variants and spec -----------------------------------------------------------------------


def test_the_default_spec_has_the_paper_first_and_a_variant_of_each_new_model():
    variants = read_spec(None)
    assert variants[0].name == PAPER and not variants[0].parameters and len(variants) >= 9
    keys = {k: v for variant in variants for k, v in variant.parameters.items()}
    assert {
        "grip",
        "safety_margin",
        "reaction_time",
        "viscosity",
        "object_damping",
        "arm_weights",
    } <= set(keys)
    grips = {v.parameters.get("grip") for v in variants}
    assert {"margin", "stop", "chance", "coupled"} <= grips


def test_variants_split_options_from_system_changes_and_refuse_by_name():
    variant = Variant.from_table(
        "v", {"grip": "margin", "safety_margin": 0.3, "mu": 0.8, "object_damping": 5.0, "mass": 1.2}
    )
    assert variant.options == {"grip": "margin", "safety_margin": 0.3}
    assert variant.system == {"mu": 0.8, "object_damping": 5.0, "mass": 1.2}
    with pytest.raises(Exception, match="gripp"):
        Variant("typo", {"gripp": 1}).check()
    with pytest.raises(Exception, match="nodes is the scorecard's"):
        Variant("n", {"nodes": 30}).check()
    with pytest.raises(Exception, match="paper"):
        variants_from({"paper": {"fn_min": 1.0}})
    assert [v.name for v in variants_from({"x": {}})] == [PAPER, "x"]


# -- the command line ------------------------------------------------------------------------


def test_command_line_writes_the_files_and_a_failing_variant_stays_in_the_table(tmp_path):
    spec = tmp_path / "small.toml"
    spec.write_text('[models.paper]\n[models.unknown_cost]\ncost = "no_such_cost"\n')
    out = tmp_path / "card"
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "bimanual.cli",
            "scorecard",
            str(spec),
            "--nodes",
            "20",
            "--motions",
            "1-3",
            "--workers",
            "1",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    for name in (
        "scorecard.csv",
        "scorecard_metrics.csv",
        "scorecard.json",
        "scorecard.png",
        "system.json",
    ):
        assert (out / name).is_file(), name
    assert "command: scorecard" in (out / ".bimanual-result").read_text()
    rows = list(csv.DictReader((out / "scorecard.csv").open()))
    assert {
        "model",
        "finding",
        "paper",
        "model_value",
        "holds",
        "status",
        "message",
        "cost",
    } <= set(rows[0])
    assert len(rows) == 2 * len(fd.FINDINGS)
    bad = [r for r in rows if r["model"] == "unknown_cost"]
    assert all(r["holds"] == "false" and r["model_value"] == "nan" for r in bad)
    assert all(r["status"] == "refused" and "no_such_cost" in r["message"] for r in bad)
    paper = {r["finding"]: r for r in rows if r["model"] == "paper"}
    assert paper["left_palm_first_1-3"]["status"] == "ok"
    assert paper["heavy_handle_raises_fint"]["holds"] == "true"  # 1.95 kg grips harder
    assert paper["table1_2-3_radius_m"]["status"] == "missing"  # 2-3 not among --motions
    description = json.loads((out / "scorecard.json").read_text())
    assert [f["name"] for f in description["findings"]] == list(fd.FINDING_NAMES)
    assert description["nodes"] == 20 and "versions" in description
    assert description["model_status"]["unknown_cost"]["status"] == "refused"
    metrics = list(csv.DictReader((out / "scorecard_metrics.csv").open()))
    assert {(r["model"], r["job"]) for r in metrics} == {
        ("paper", "1-3"),
        ("paper", "4-1@light"),
        ("paper", "4-1@heavy"),
        ("paper", "1-4@light"),
        ("paper", "1-4@heavy"),
    }


def test_warm_started_jobs_reach_the_cold_optima_in_fewer_iterations():
    """Oracle: the same scorecard with every job solved cold (``warm_start=False``). The heavy
    handle's free-grip jobs start from the light handle's (`run.job_groups`): the same
    objectives (1e-8) in fewer iterations, and the metrics say where each job started."""
    runs = {
        warm: bm.scorecard({"paper": {}}, motions=["1-4"], nodes=20, workers=0, warm_start=warm)
        for warm in (True, False)
    }
    warm, cold = ({row["job"]: row for row in runs[w].metrics} for w in (True, False))
    assert list(warm) == list(cold) == ["1-4", "4-1@light", "4-1@heavy", "1-4@light", "1-4@heavy"]
    for job, row in warm.items():
        assert row["status"] == cold[job]["status"] == "solved", row["message"]
        assert row["objective"] == pytest.approx(cold[job]["objective"], rel=1e-8)
        assert cold[job]["warm_start_from"] == ""
    started = {job: row["warm_start_from"] for job, row in warm.items()}
    assert started == {
        "1-4": "",
        "4-1@light": "",
        "4-1@heavy": "4-1@light",
        "1-4@light": "",  # from the given grip it took more iterations than cold
        "1-4@heavy": "1-4@light",
    }
    iterations = lambda rows: sum(rows[j]["iterations"] for j in started if started[j])  # noqa: E731
    assert iterations(warm) < iterations(cold)
    assert runs[True].description()["warm_start"] and not runs[False].description()["warm_start"]


def test_ctrl_c_on_a_scorecard_is_one_line_exit_130_and_writes_nothing(tmp_path):
    """SIGINT to the process group (a terminal's Ctrl-C) while two Dask workers solve: exit 130,
    the header and one line, no traceback of Dask or of its workers, no results folder."""
    import threading
    import time

    from cli_helpers import interrupt_group, start_in_session

    process = start_in_session("scorecard", "--out", "out", "--nodes", "30", cwd=tmp_path)
    watchdog = threading.Timer(120, process.kill)  # a header that never comes ends the wait
    watchdog.start()
    try:
        assert process.stderr.readline().startswith("scorecard: 10 models")
        watchdog.cancel()
        time.sleep(4.0)  # the cluster is up and its workers solve (a solve takes 0.2-1 s)
        assert process.poll() is None, "the scorecard ended before the Ctrl-C"
    finally:
        err = interrupt_group(process)
    assert process.returncode == 130, err
    assert err == "bimanual: interrupted; earlier results are as they were\n", err
    assert not (tmp_path / "out").exists()
