"""The fit of a model to the findings (`bimanual.scorecards.fit`): the radius error by hand,
the fit spec, and the grid and local search on a stand-in scorecard whose optimum is known."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from bimanual.errors import InputError
from bimanual.scorecards import fit as fit_module
from bimanual.scorecards.findings import TABLE1_M
from bimanual.scorecards.fit import RADIUS_CLIP_M, Point, radius_error, read_fit_spec


def rows_with_radii(model: str, radii: dict[str, float]) -> list[dict]:
    return [
        {"model": model, "finding": f"table1_{motion}_radius_m", "model_value": value}
        for motion, value in radii.items()
    ]


def test_radius_error_by_hand():
    means = {m: float(np.mean(v)) for m, v in TABLE1_M.items()}
    exact = rows_with_radii("a", means)
    assert radius_error(exact, "a") == pytest.approx(0.0, abs=1e-12)
    # 2-3 off by 0.2 m, the rest exact: a mean of 0.05 m over the four motions
    shifted = rows_with_radii("b", {**means, "2-3": means["2-3"] + 0.2})
    assert radius_error(shifted, "b") == pytest.approx(0.05, abs=1e-12)
    # a straight path (inf) counts as the clip, 10 m
    straight = rows_with_radii("c", {**means, "4-1": math.inf})
    assert radius_error(straight, "c") == pytest.approx((RADIUS_CLIP_M - means["4-1"]) / 4)


def test_more_findings_always_beat_a_better_radius():
    many = Point({}, holds=5, radius_error_m=9.9, status="solved")
    fewer = Point({}, holds=4, radius_error_m=0.0, status="solved")
    tie = Point({}, holds=5, radius_error_m=0.1, status="solved")
    refused = Point({}, holds=0, radius_error_m=math.inf, status="refused")
    assert many.score < fewer.score and tie.score < many.score and refused.score == math.inf


def test_the_shipped_fit_spec_has_a_grid_for_each_new_model():
    spec = read_fit_spec()
    assert set(spec) >= {
        "margin",
        "stop",
        "chance",
        "coupled",
        "commanded",
        "damped",
        "arm_weights",
    }
    base, grid = spec["commanded"]
    assert base["cost"] == "commanded_torque_change" and len(grid["viscosity"]) == 3
    assert spec["stop"][1] == {"reaction_time": [0.06, 0.12, 0.24]}


def test_a_spec_without_a_grid_is_refused(tmp_path):
    path = tmp_path / "fit.toml"
    path.write_text('[fit.stop]\ngrip = "stop"\nreaction_time = 0.1\n')
    with pytest.raises(InputError, match=r"\[fit.stop\] has no grid"):
        read_fit_spec(path)


def test_grid_then_search_find_a_known_optimum(monkeypatch):
    """A stand-in scorecard: 6 findings hold within 0.05 s of a reaction time of 0.2 s, 4
    elsewhere, and the radius error is |Delta - 0.2|: the search must end near 0.2 s. Every
    scorecard run, the grid's and the search's, is given the fit's warm_start."""
    calls, warm_starts = [], []

    def scorecard(
        variants, nodes, workers, client=None, paper=True, compile=False, warm_start=True
    ):
        calls.append(len(variants))
        warm_starts.append(warm_start)
        rows, counts, statuses = [], {}, {}
        for variant in variants:
            delta = variant.options.get("reaction_time", 0.12)
            counts[variant.name] = 6 if abs(delta - 0.2) < 0.05 else 4
            statuses[variant.name] = {"status": "solved", "message": ""}
            error = abs(delta - 0.2)
            means = {
                m: float(np.mean(v)) + (error if m == "2-3" else 0.0) * 4
                for m, v in TABLE1_M.items()
            }
            rows += rows_with_radii(variant.name, means)
        return SimpleNamespace(rows=rows, statuses=statuses, holds_count=lambda: counts)

    monkeypatch.setattr("bimanual.scorecards.run.scorecard", scorecard)
    spec = {"stop": ({"grip": "stop"}, {"reaction_time": [0.06, 0.12, 0.3]})}
    fits = fit_module.fit_scorecard(spec, nodes=20, workers=0, evaluations=8, warm_start=False)
    fit = fits["stop"]
    assert [p.parameters["reaction_time"] for p in fit.grid] == [0.06, 0.12, 0.3]
    assert calls[0] == 3 and len(fit.searched) <= 8
    assert len(warm_starts) == 1 + len(fit.searched) > 1 and not any(warm_starts)
    best = fit.best
    assert best.holds == 6 and abs(best.parameters["reaction_time"] - 0.2) < 0.05
    assert best.radius_error_m < 0.05  # better than every grid point's (0.08 at best)


def test_the_fit_command_writes_its_points(tmp_path):
    """``bimanual scorecard --fit FIT.toml`` as a user runs it: one model, a grid of one point,
    no search, N = 10 on one worker; fit.json and fit.csv name the point and what holds."""
    import csv
    import json
    import subprocess
    import sys

    spec = tmp_path / "fit.toml"
    spec.write_text('[fit.stop]\ngrip = "stop"\nreaction_time = [0.2]\n')
    out = tmp_path / "fit"
    args = [
        "scorecard",
        "--fit",
        str(spec),
        "--nodes",
        "10",
        "--workers",
        "1",
        "--evaluations",
        "0",
        "--out",
        str(out),
    ]
    done = subprocess.run(
        [sys.executable, "-m", "bimanual.cli", *args], capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stderr
    assert "stop" in done.stdout and "findings hold" in done.stdout
    description = json.loads((out / "fit.json").read_text())
    best = description["fits"]["stop"]["best"]
    assert best["parameters"] == {"reaction_time": 0.2} and best["status"] in ("solved", "partial")
    rows = list(csv.DictReader((out / "fit.csv").open()))
    assert [r["stage"] for r in rows] == ["grid"] and rows[0]["parameters"] == "reaction_time=0.2"
    assert int(rows[0]["holds"]) == len([h for h in rows[0]["holding"].split(";") if h])
