"""``bimanual export`` and `bimanual.exports`: OpenSim motion (.mot), TRC markers and CSV.

The files are read back with the small readers below, written from OpenSim's description of the
formats (a ``.mot`` header of ``key=value`` lines closed by ``endheader``, then a row of column
labels and tab-separated numbers; a ``.trc`` of five header lines, the third holding the values
of the second's ``DataRate ... OrigNumFrames``, the fourth the marker names, the fifth
``X1 Y1 Z1 ...``, then ``Frame# Time X1 Y1 Z1 ...`` rows), not from the writer. The oracles:
``solution.csv``'s radians times 180/pi, Pinocchio's forward kinematics of the solution's joint
angles, the handle pose of ``solution.csv``, the gantry arms whose slides are the handle's x and
y, and the counts of the data themselves.
"""

from __future__ import annotations

import json
import math
import shutil

import numpy as np
import pinocchio as pin
import pytest
from cli_helpers import run_subprocess

from bimanual.system import BimanualSystem

# -- readers written from the format descriptions -----------------------------------------------


def read_mot(path):
    """``(name, header dict, column labels, rows)`` of an OpenSim motion file."""
    lines = path.read_text().splitlines()
    end = lines.index("endheader")
    header = dict(line.split("=", 1) for line in lines[1:end] if "=" in line)
    labels = lines[end + 1].split("\t")
    rows = np.array([[float(v) for v in line.split()] for line in lines[end + 2 :] if line.strip()])
    return lines[0], header, labels, rows


def read_trc(path):
    """``(first line fields, header dict, marker names, axis labels, rows)`` of a TRC file."""
    lines = path.read_text().splitlines()
    first = lines[0].split("\t")
    header = dict(zip(lines[1].split("\t"), lines[2].split("\t")))
    names = [field for field in lines[3].split("\t")[2:] if field]
    axes = [field for field in lines[4].split("\t") if field]
    rows = np.array([[float(v) for v in line.split("\t")] for line in lines[5:] if line.strip()])
    return first, header, names, axes, rows


def toolkit_to_opensim_mm(points_m):
    """Toolkit world (x right, y forward, z up) [m] to OpenSim ground (X forward, Y up,
    Z right) [mm], by hand."""
    x, y, z = points_m[:, 0], points_m[:, 1], points_m[:, 2]
    return 1000.0 * np.column_stack([y, z, x])


def palm_fk(arm, q_rows):
    """The palm frame's origin by Pinocchio's forward kinematics at each row of ``q`` [m]."""
    data = arm.model.createData()
    points = []
    for q in q_rows:
        pin.framesForwardKinematics(arm.model, data, np.asarray(q, dtype=float))
        points.append(data.oMf[arm.palm_id].translation.copy())
    return np.array(points)


def table(path):
    return np.genfromtxt(path, delimiter=",", names=True)


def q_columns(solution_table, side):
    return [n for n in solution_table.dtype.names if n.startswith(f"q_{side}_")]


# -- fixtures -------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def planar(tmp_path_factory):
    """A planar 1-3 result folder, solved as a user solves it."""
    out = tmp_path_factory.mktemp("export") / "planar"
    args = ("solve", "1-3", "--nodes", "20", "--no-compile", "--no-figures", "--out", out)
    solved = run_subprocess(*args)
    assert solved.returncode == 0, solved.stderr
    return out


def export(*args):
    """``bimanual export ARGS`` as a user runs it."""
    return run_subprocess("export", *args)


# -- planar ---------------------------------------------------------------------------------------


def test_mot_holds_the_joint_angles_in_degrees(planar, tmp_path):
    out = tmp_path / "1-3.mot"
    result = export(planar, "--format", "mot", "--out", out)
    assert result.returncode == 0, result.stderr
    name, header, labels, rows = read_mot(out)
    solution = table(planar / "solution.csv")
    joints = q_columns(solution, "left") + q_columns(solution, "right")
    assert name == "bimanual 1-3"
    assert header["version"] == "1" and header["inDegrees"] == "yes"
    assert int(header["nRows"]) == rows.shape[0] == len(solution)
    assert int(header["nColumns"]) == rows.shape[1] == len(labels) == 1 + len(joints)
    assert labels == ["time"] + [n[2:] for n in joints]  # left_1 ... right_3
    assert np.allclose(rows[:, 0], solution["t"], atol=1e-12)
    radians = np.column_stack([solution[n] for n in joints])
    assert np.abs(rows[:, 1:] - radians * 180.0 / math.pi).max() < 1e-6


def test_trc_holds_the_handle_and_palms_by_forward_kinematics(planar, tmp_path):
    out = tmp_path / "1-3.trc"
    result = export(planar, "--format", "trc", "--out", out)
    assert result.returncode == 0, result.stderr
    first, header, names, axes, rows = read_trc(out)
    solution = table(planar / "solution.csv")
    frames = len(solution)
    assert first[:3] == ["PathFileType", "4", "(X/Y/Z)"] and first[3] == "1-3.trc"
    assert names == ["handle", "palm_left", "palm_right"]
    assert axes == [f"{a}{i}" for i in (1, 2, 3) for a in "XYZ"]
    assert header["Units"] == "mm"
    assert int(header["NumFrames"]) == int(header["OrigNumFrames"]) == rows.shape[0] == frames
    assert int(header["NumMarkers"]) == len(names) == (rows.shape[1] - 2) // 3
    assert float(header["DataRate"]) == pytest.approx(20.0)  # 20 intervals in 1 s
    assert float(header["CameraRate"]) == float(header["DataRate"])
    assert header["OrigDataStartFrame"] == "1"
    assert np.array_equal(rows[:, 0], np.arange(1, frames + 1))
    assert np.allclose(rows[:, 1], np.arange(frames) / 20.0, atol=1e-12)
    system = BimanualSystem.from_json(planar / "system.json")
    handle = np.column_stack([solution["x"], solution["y"], np.zeros(frames)])
    assert np.abs(rows[:, 2:5] - toolkit_to_opensim_mm(handle)).max() < 1e-5
    for side, columns in (("left", slice(5, 8)), ("right", slice(8, 11))):
        q = np.column_stack([solution[n] for n in q_columns(solution, side)])
        fk = toolkit_to_opensim_mm(palm_fk(system.arms[side], q))
        assert np.abs(rows[:, columns] - fk).max() < 1e-3  # 1 micrometre
    width = np.linalg.norm(rows[:, 8:11] - rows[:, 5:8], axis=1)
    assert np.allclose(width, 1000.0 * system.handle.width, atol=1e-5)


def test_csv_holds_angles_and_points_in_si_units(planar, tmp_path):
    out = tmp_path / "1-3.csv"
    result = export(planar, "--out", out)  # the format from the suffix
    assert result.returncode == 0, result.stderr
    exported = table(out)
    solution = table(planar / "solution.csv")
    assert exported.dtype.names[0] == "t_s" and len(exported) == len(solution)
    for name in q_columns(solution, "left") + q_columns(solution, "right"):
        assert np.abs(exported[f"{name[2:]}_rad"] - solution[name]).max() < 1e-12
    system = BimanualSystem.from_json(planar / "system.json")
    for side in ("left", "right"):
        q = np.column_stack([solution[n] for n in q_columns(solution, side)])
        fk = palm_fk(system.arms[side], q)
        got = np.column_stack([exported[f"palm_{side}_{a}_m"] for a in "xyz"])
        assert np.abs(got - fk).max() < 1e-9
    assert np.abs(exported["handle_x_m"] - solution["x"]).max() < 1e-12
    assert np.abs(exported["handle_z_m"]).max() == 0.0


def test_a_non_uniform_grid_is_resampled_for_trc(planar, tmp_path):
    """Nodes at ``t = s^1.3`` (not uniform): the TRC holds as many frames, equally spaced,
    each the linear interpolation of the handle pose between nodes."""
    warped = tmp_path / "warped"
    shutil.copytree(planar, warped)
    lines = (warped / "solution.csv").read_text().splitlines()
    n = len(lines) - 1
    times = (np.arange(n) / (n - 1)) ** 1.3
    rows = [lines[0]] + [
        ",".join([repr(float(t))] + line.split(",")[1:]) for t, line in zip(times, lines[1:])
    ]
    (warped / "solution.csv").write_text("\n".join(rows) + "\n")
    out = tmp_path / "warped.trc"
    result = export(warped, "--format", "trc", "--out", out)
    assert result.returncode == 0, result.stderr
    assert "resampled" in result.stderr
    _, header, _, _, data = read_trc(out)
    assert data.shape[0] == int(header["NumFrames"]) == n
    assert float(header["DataRate"]) == pytest.approx((n - 1) / 1.0)
    assert np.allclose(np.diff(data[:, 1]), 1.0 / (n - 1), atol=1e-9)
    solution = table(warped / "solution.csv")
    expected_y = np.interp(data[:, 1], solution["t"], solution["y"])  # OpenSim X = toolkit y
    assert np.abs(data[:, 2] - 1000.0 * expected_y).max() < 1e-5


def test_rate_resamples_every_format(planar, tmp_path):
    out = tmp_path / "100hz.mot"
    result = export(planar, "--out", out, "--rate", "100")
    assert result.returncode == 0, result.stderr
    _, header, _, rows = read_mot(out)
    assert int(header["nRows"]) == rows.shape[0] == 101
    assert np.allclose(rows[:, 0], np.arange(101) / 100.0, atol=1e-12)
    solution = table(planar / "solution.csv")
    expected = np.degrees(np.interp(rows[:, 0], solution["t"], solution["q_left_2"]))
    assert np.abs(rows[:, 2] - expected).max() < 1e-6


def test_prismatic_joints_stay_in_metres(tmp_path):
    """Gantry arms (slide x, slide y, turn z about the handle centre): in the ``.mot`` the
    slides are the handle's x and y [m], the turn its phi [deg]."""
    from gantry import write_gantry_system

    import bimanual as bm
    from bimanual.exports import export_motion

    system = BimanualSystem.from_json(write_gantry_system(tmp_path))
    task = bm.Task(start=(-0.1, 0.40, 0.0), goal=(0.1, 0.50, 0.2), duration=1.0)
    solution = bm.solve(system, task, nodes=20, compile=False)
    assert solution.status == "solved", solution.message
    out = tmp_path / "gantry.mot"
    export_motion(solution, out)
    _, _, labels, rows = read_mot(out)
    assert labels == ["time", "left_1", "left_2", "left_3", "right_1", "right_2", "right_3"]
    for side in (1, 4):
        assert np.abs(rows[:, side] - solution.p[:, 0]).max() < 1e-9
        assert np.abs(rows[:, side + 1] - solution.p[:, 1]).max() < 1e-9
    assert np.abs(rows[:, 3] - np.degrees(solution.p[:, 2])).max() < 1e-6


# -- bad input: exit 2 naming it, nothing written -----------------------------------------------


def _nothing_written(folder, out):
    assert not out.exists()
    assert not [p for p in folder.iterdir() if p.name.startswith(f".{out.name}")]


def test_a_failed_solve_is_refused(planar, tmp_path, cli):
    failed = tmp_path / "failed"
    shutil.copytree(planar, failed)
    summary = json.loads((failed / "summary.json").read_text())
    summary.update(status="failed", message="IPOPT: Maximum_Iterations_Exceeded")
    (failed / "summary.json").write_text(json.dumps(summary))
    marker = (failed / ".bimanual-result").read_text().replace("succeeded", "failed")
    (failed / ".bimanual-result").write_text(marker)  # as solve marks a failed run
    out = tmp_path / "x.mot"
    result = cli("export", failed, "--format", "mot", "--out", out)
    assert result.returncode == 2
    assert f"bimanual: error: {failed}: the solve did not succeed (status failed" in result.stderr
    assert "Traceback" not in result.stderr and len(result.stderr.splitlines()) == 1
    _nothing_written(tmp_path, out)


def test_an_earlier_file_is_kept_when_the_export_is_refused(tmp_path, cli):
    out = tmp_path / "kept.trc"
    out.write_text("earlier\n")
    result = cli("export", tmp_path / "missing", "--out", out)
    assert result.returncode == 2 and "missing: not a folder" in result.stderr
    assert out.read_text() == "earlier\n"


@pytest.mark.parametrize(
    ("setup", "extra", "message"),
    [
        ("missing", (), "missing: not a folder"),
        ("empty", (), "empty: system.json not found (not a result folder"),
        ("planar", ("--format", "osim"), "argument --format: invalid choice: 'osim'"),
        ("planar", ("--rate", "0"), "argument --rate: must be a number"),
        ("planar", ("--rate", "0.5"), "--rate 0.5 Hz gives fewer than two frames in 1 s"),
    ],
)
def test_bad_input_is_exit_2_naming_it(setup, extra, message, planar, tmp_path, cli):
    source = {"missing": tmp_path / "missing", "empty": tmp_path / "empty", "planar": planar}
    (tmp_path / "empty").mkdir()
    out = tmp_path / "out.mot"
    result = cli("export", source[setup], "--out", out, *extra)
    assert result.returncode == 2, result.stderr
    assert message in result.stderr and "Traceback" not in result.stderr
    _nothing_written(tmp_path, out)


def test_an_unknown_suffix_without_format_is_refused(planar, tmp_path, cli):
    out = tmp_path / "motion.txt"
    result = cli("export", planar, "--out", out)
    assert result.returncode == 2
    assert "--out" in result.stderr and "'txt' is not one of mot, trc, csv" in result.stderr
    _nothing_written(tmp_path, out)


def test_out_dash_is_refused_not_written_as_a_file_named_dash(planar, tmp_path, cli):
    """``--out -`` means standard output to ``animate``; an export is a file: refused naming
    ``--out`` (before: a file ``./-`` was written)."""
    result = cli("export", planar, "--format", "mot", "--out", "-", cwd=tmp_path)
    assert result.returncode == 2 and "--out -: export writes a file" in result.stderr
    assert not (tmp_path / "-").exists()


# -- 3-D ------------------------------------------------------------------------------------------


def test_a_3d_result_exports_degrees_and_forward_kinematics(spatial_source, tmp_path):
    """The human pair (example-robot-data, N = 10): the ``.mot`` columns are ``solution.csv``'s
    ``q_`` columns in degrees; the TRC's palms are Pinocchio's palm frames at those angles."""
    from bimanual.spatial.system import SpatialSystem

    mot, trc = tmp_path / "human.mot", tmp_path / "human.trc"
    for out in (mot, trc):
        result = export(spatial_source, "--out", out)
        assert result.returncode == 0, result.stderr
    solution = table(spatial_source / "solution.csv")
    joints = q_columns(solution, "left") + q_columns(solution, "right")
    _, header, labels, rows = read_mot(mot)
    assert labels == ["time"] + [n[2:] for n in joints]
    assert int(header["nColumns"]) == rows.shape[1] == 1 + len(joints) == 15
    assert int(header["nRows"]) == rows.shape[0] == len(solution)
    radians = np.column_stack([solution[n] for n in joints])
    assert np.abs(rows[:, 1:] - np.degrees(radians)).max() < 1e-6
    _, header, names, _, data = read_trc(trc)
    assert int(header["NumFrames"]) == data.shape[0] == len(solution)
    description = json.loads((spatial_source / "system.json").read_text())
    system = SpatialSystem.from_description(description, spatial_source)
    for k, side in enumerate(("left", "right")):
        q = np.column_stack([solution[n] for n in q_columns(solution, side)])
        fk = toolkit_to_opensim_mm(palm_fk(system.arms[side], q))
        columns = slice(5 + 3 * k, 8 + 3 * k)
        assert np.abs(data[:, columns] - fk).max() < 1e-2  # 10 micrometres
    handle = np.column_stack([solution["x"], solution["y"], np.zeros(len(solution))])
    assert np.abs(data[:, 2:5] - toolkit_to_opensim_mm(handle)).max() < 1e-5


# -- OpenSim's own readers ------------------------------------------------------------------------

OPENSIM_READER = """
import json, sys
import opensim as osim

mot, trc = sys.argv[1], sys.argv[2]
motion = osim.TimeSeriesTable(mot)
markers = osim.MarkerData(trc)
units = markers.getUnits().getAbbreviation()
markers.convertToUnits(osim.Units(osim.Units.Meters))
frames = markers.getNumFrames()
print(json.dumps({
    "labels": list(motion.getColumnLabels()),
    "in_degrees": motion.getTableMetaDataAsString("inDegrees"),
    "time": list(motion.getIndependentColumn()),
    "columns": [list(motion.getDependentColumnAtIndex(j).to_numpy())
                for j in range(motion.getNumColumns())],
    "units": units,
    "rate": markers.getDataRate(),
    "frames": frames,
    "markers": {
        markers.getMarkerNames().get(m): [
            [markers.getFrame(k).getMarker(m).get(i) for i in range(3)] for k in range(frames)
        ]
        for m in range(markers.getMarkerNames().getSize())
    },
}))
"""


def test_opensim_reads_the_files_as_written(planar, tmp_path):
    """OpenSim 4's own readers (``TimeSeriesTable`` for the ``.mot``, ``MarkerData`` for the
    ``.trc``, converted by OpenSim to metres), in a process of their own (OpenSim's library
    carries a CasADi of its own that clashes with the toolkit's in one process), hold the
    degrees of ``solution.csv``'s radians and the palm frames of Pinocchio's forward
    kinematics."""
    import subprocess
    import sys

    from bimanual.exports import export_motion

    # OpenSim writes opensim.log into the working folder: the test's own
    probe = subprocess.run(
        [sys.executable, "-c", "import opensim"], capture_output=True, cwd=tmp_path
    )
    if probe.returncode != 0:
        pytest.skip("the opensim package is not installed")
    mot, trc = tmp_path / "1-3.mot", tmp_path / "1-3.trc"
    export_motion(planar, mot)
    export_motion(planar, trc)
    read = subprocess.run(
        [sys.executable, "-c", OPENSIM_READER, str(mot), str(trc)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert read.returncode == 0, read.stderr
    opensim = json.loads(read.stdout.splitlines()[-1])
    solution = table(planar / "solution.csv")
    joints = q_columns(solution, "left") + q_columns(solution, "right")
    assert opensim["labels"] == [n[2:] for n in joints] and opensim["in_degrees"] == "yes"
    assert np.allclose(opensim["time"], solution["t"], atol=1e-12)
    for values, name in zip(opensim["columns"], joints):
        assert np.abs(np.array(values) - np.degrees(solution[name])).max() < 1e-6
    assert opensim["units"] == "mm" and opensim["rate"] == pytest.approx(20.0)
    assert opensim["frames"] == len(solution)
    system = BimanualSystem.from_json(planar / "system.json")
    for side in ("left", "right"):
        q = np.column_stack([solution[n] for n in q_columns(solution, side)])
        expected = toolkit_to_opensim_mm(palm_fk(system.arms[side], q)) / 1000.0
        assert np.abs(np.array(opensim["markers"][f"palm_{side}"]) - expected).max() < 1e-6
