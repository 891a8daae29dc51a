"""Studies (femurbook.pipeline.study): the study file's checks, the sensitivity measures against
analytic values, and studies on Dask -- a LocalCluster against plain ``run_femur``
calls, a kill and restart, a failing run, an external scheduler and worker."""
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from femurbook import FemurbookError
from femurbook.pipeline.study import (StudyError, collect, load_study, parse_study, read_table, sobol_indices,
                             standardised_regression)

QUICK = {"quick": True, "max_iter": 8}
STRAINS = [1150e-6, 1350e-6]
# outputs every plain run_femur summary has (calcar_mm is the study's own)
OUTPUTS = ["iterations", "converged", "effective_bars", "trabecular_volume_mm3", "cortical_volume_mm3", "bvtv.10",
           "cortex.head_mm", "groups.head_vs_joint_force.compression.volume_mm3", "neck_shaft_angle", "length"]


def _study(factors, design="grid", base=QUICK, outputs=OUTPUTS, **head):
    return {"study": {"name": "t", "design": design, **head}, "base": dict(base), "factors": factors,
            "outputs": {"collect": outputs}}


def _toml(d) -> str:
    """A small TOML writer for the test's study dicts (tables of scalars, lists and inline tables)."""
    def val(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{" + ", ".join(f"{k} = {val(x)}" for k, x in v.items()) + "}"
        return repr(v)

    return "\n".join(f"[{t}]\n" + "\n".join(f"{json.dumps(k)} = {val(v)}" for k, v in body.items()) + "\n"
                     for t, body in d.items())


# --------------------------------------------------------------------------- validation
@pytest.mark.parametrize("factors, outputs, words", [
    ({"mode_one": [1.0]}, OUTPUTS, ["unknown factor 'mode_one'", "mode_1"]),
    ({"target_strian": [1e-3]}, OUTPUTS, ["unknown factor", "did you mean 'target_strain'"]),
    ({"mode_27": [1.0]}, OUTPUTS, ["unknown factor 'mode_27'"]),
    ({"mode_1": [1.0]}, ["effective_bar"], ["unknown output 'effective_bar'", "did you mean 'effective_bars'"]),
    ({"mode_1": {"range": [2.0, -2.0], "levels": 3}}, OUTPUTS, ["mode_1", "low < high"]),
    ({"target_strain": {"range": [1e-3, 1e-3], "levels": 2}}, OUTPUTS, ["target_strain", "low < high"]),
    ({"mode_1": [4.0]}, OUTPUTS, ["mode_1", "±3 SD"]),
    ({"k": [2]}, OUTPUTS, ["factor k", "outside the range"]),
    ({"k": [12.5]}, OUTPUTS, ["factor k", "whole number"]),
    ({"edge": [-1.0]}, OUTPUTS, ["factor edge"]),
    ({"target_strain": [2e-3]}, OUTPUTS, ["run-000", "target_strain", "lazy zone"]),
    ({"lazy_zone_low": [1.6e-3]}, OUTPUTS, ["run-000", "lazy_zone"]),
    ({"mode_1": {"range": [-1.0, 1.0]}}, OUTPUTS, ["mode_1", "levels"]),
    ({"mode_1": "big"}, OUTPUTS, ["mode_1", "list of values"]),
    ({}, OUTPUTS, ["[factors] is empty"]),
    ({"loads": ["stance,jogging"]}, OUTPUTS, ["factor loads", "jogging"]),
    ({"contact": ["spread"]}, OUTPUTS, ["factor contact", "'point', 'distributed'", "found 'spread'"]),
    ({"supports": ["free"], "load_scale": [2.0]}, OUTPUTS, ["load_scale scales the paper's load case only"]),
])
def test_study_file_errors_name_the_problem(factors, outputs, words):
    with pytest.raises(StudyError) as err:
        parse_study(_study(factors, outputs=outputs), source="bad.toml")
    msg = str(err.value)
    assert msg.startswith("bad.toml: ")
    for w in words:
        assert w in msg, msg
    assert isinstance(err.value, FemurbookError)


def test_study_file_head_and_base_errors(tmp_path):
    with pytest.raises(StudyError, match=r"\[study\] design: expected one of .*found .latin."):
        parse_study(_study({"mode_1": [1.0]}, design="latin"))
    with pytest.raises(StudyError, match="needs seed"):
        parse_study(_study({"mode_1": {"distribution": "normal"}}, design="random", samples=4))
    with pytest.raises(StudyError, match="factor k: unknown key .distribution. \\(distribution = \"normal\" is for shape modes only\\)"):
        parse_study(_study({"k": {"distribution": "normal"}}, design="random", samples=4, seed=1))
    with pytest.raises(StudyError, match="needs every factor as range"):
        parse_study(_study({"mode_1": [1.0, 2.0]}, design="sobol", samples=4, seed=1))
    with pytest.raises(StudyError, match=r"\[base\] max_iter: expected a whole number .*found .ten. \(text\)"):
        parse_study(_study({"mode_1": [1.0]}, base={"max_iter": "ten"}))
    with pytest.raises(StudyError, match="both in \\[base\\] and in \\[factors\\]"):
        parse_study(_study({"mode_1": [1.0]}, base={"mode_1": 0.5}))
    with pytest.raises(StudyError, match="surface file .*nothere.stl does not exist"):
        parse_study(_study({"surface": ["nothere.stl"]}), folder=tmp_path)
    bad = tmp_path / "bad.toml"
    bad.write_text("[study\nname = 1")
    with pytest.raises(StudyError, match="not valid TOML"):
        load_study(bad)
    with pytest.raises(StudyError, match="no study file"):
        load_study(tmp_path / "missing.toml")


def test_designs_expand_as_documented():
    grid = parse_study(_study({"mode_1": [-2.0, 2.0], "target_strain": {"range": [1.1e-3, 1.4e-3], "levels": 3}}))
    assert len(grid.runs) == 6 and grid.runs[0].id == "run-000"
    assert sorted({r.values["target_strain"] for r in grid.runs}) == pytest.approx([1.1e-3, 1.25e-3, 1.4e-3])
    oat = parse_study(_study({"mode_1": [-2.0, 2.0], "k": [12, 16]}, design="one-at-a-time"))
    # base run, mode_1 twice, k = 12 (k = 16 is the base run again)
    assert [r.values for r in oat.runs] == [{"mode_1": 0.0, "k": 16}, {"mode_1": -2.0, "k": 16},
                                           {"mode_1": 2.0, "k": 16}, {"mode_1": 0.0, "k": 12}]
    a = parse_study(_study({"mode_1": {"distribution": "normal"}, "mode_2": {"range": [-1.0, 1.0]}},
                           design="random", samples=50, seed=7))
    b = parse_study(_study({"mode_1": {"distribution": "normal"}, "mode_2": {"range": [-1.0, 1.0]}},
                           design="random", samples=50, seed=7))
    assert [r.values for r in a.runs] == [r.values for r in b.runs]          # repeatable
    m1 = np.array([r.values["mode_1"] for r in a.runs])
    assert abs(m1.mean()) < 0.5 and 0.6 < m1.std() < 1.4 and np.all(np.abs(m1) <= 3)


def test_standardised_regression_of_a_linear_model():
    # y = 3 x1 - x2 exactly: SRC_j = b_j sd(x_j) / sd(y), R² = 1
    rng = np.random.default_rng(0)
    x1, x2 = rng.uniform(0, 1, 40), rng.uniform(0, 2, 40)
    y = 3 * x1 - x2
    rows = [{"state": "done", "a": p, "b": q, "y": v} for p, q, v in zip(x1, x2, y)]
    rows.append({"state": "failed", "a": 0.5, "b": 0.5, "y": float("nan")})   # ignored
    res = {r["factor"]: r for r in standardised_regression(rows, ["a", "b"], ["y"])}
    assert res["a"]["src"] == pytest.approx(3 * x1.std() / y.std(), rel=1e-9)
    assert res["b"]["src"] == pytest.approx(-x2.std() / y.std(), rel=1e-9)
    assert res["a"]["r2"] == pytest.approx(1.0, abs=1e-12) and res["a"]["n"] == 40
    assert (res["a"]["rank"], res["b"]["rank"]) == (1, 2)


def test_sobol_indices_of_the_ishigami_function():
    pytest.importorskip("SALib")
    # Ishigami & Homma (1990), a = 7, b = 0.1, inputs uniform on [-pi, pi]; analytic indices
    # S1 = (0.3139, 0.4424, 0), ST = (0.5576, 0.4424, 0.2437) (Saltelli et al. 2008, Global Sensitivity Analysis)
    names = {"mode_1": (-3.0, 3.0), "mode_2": (-1.0, 1.0), "load_scale": (0.5, 1.5)}
    study = parse_study(_study({k: {"range": list(v)} for k, v in names.items()}, design="sobol",
                               samples=1024, seed=3, outputs=["effective_bars"]))
    assert len(study.runs) == 1024 * (3 + 2)
    rows = []
    for r in study.runs:
        x = [-math.pi + 2 * math.pi * (r.values[k] - lo) / (hi - lo) for k, (lo, hi) in names.items()]
        y = math.sin(x[0]) + 7 * math.sin(x[1]) ** 2 + 0.1 * x[2] ** 4 * math.sin(x[0])
        rows.append({"state": "done", "effective_bars": y, **r.values})
    s = {r["factor"]: r for r in sobol_indices(study, rows)}
    for k, s1, st in zip(names, (0.3139, 0.4424, 0.0), (0.5576, 0.4424, 0.2437)):
        assert s[k]["S1"] == pytest.approx(s1, abs=0.05)
        assert s[k]["ST"] == pytest.approx(st, abs=0.05)


# --------------------------------------------------------------------------- studies on Dask
@pytest.fixture(scope="module")
def plain_runs(tmp_path_factory):
    """Two plain run_femur calls: the quick femur at the two target strains."""
    from femurbook.pipeline.run import run_femur
    from femurbook.method.mechanostat import PAPER

    out = {}
    for ts in STRAINS:
        params = PAPER.replace(mechanostat=PAPER.mechanostat.__class__(target_strain=ts))
        out[ts] = run_femur(out=tmp_path_factory.mktemp("plain"), quick=True, max_iter=QUICK["max_iter"],
                            params=params, progress=False, make_figures=False, log=lambda *a: None)
    return out


@pytest.fixture(scope="module")
def study_file(tmp_path_factory):
    d = tmp_path_factory.mktemp("study")
    f = d / "two.toml"
    f.write_text(_toml(_study({"target_strain": STRAINS})))
    return f


def _assert_same_as_plain(rows, plain):
    assert [r["state"] for r in rows] == ["done", "done"]
    for r in rows:
        s = plain[r["target_strain"]]
        # a worker runs the same code on the same CPU, only its solver's thread count may differ: that
        # moves strains by round-off, never a section (the margins of femurbook.method.sections), so
        # everything made of sections and geometry is identical: counts, volumes, BV/TV, cortex
        assert r["iterations"] == s["iterations"] and r["converged"] == float(s["converged"])
        assert r["neck_shaft_angle"] == s["landmarks"]["neck_shaft_angle"] and r["length"] == s["landmarks"]["length"]
        assert r["effective_bars"] == s["effective_bars"]
        for key, v in (("trabecular_volume_mm3", s["trabecular_volume_mm3"]),
                       ("cortical_volume_mm3", s["cortical_volume_mm3"]), ("bvtv.10", s["bvtv"]["10"]),
                       ("cortex.head_mm", s["cortex"]["head_mm"])):
            assert r[key] == v, key
        # the tension/compression split also reads each bar's strain sign: a bar strained at round-off
        # level could change group with the thread count, so its volume is held to 1e-6, not to the bit
        key = "groups.head_vs_joint_force.compression.volume_mm3"
        assert r[key] == pytest.approx(s["groups"]["head_vs_joint_force"]["compression"]["volume_mm3"], rel=1e-6)


def _same_tables(a, b):
    keys = [k for k in a[0] if k != "run_time_s"]
    assert [[r[k] for k in keys] for r in a] == [[r[k] for k in keys] for r in b]


@pytest.fixture(scope="module")
def local_study(study_file, tmp_path_factory):
    from femurbook.pipeline.study import run_study

    out = tmp_path_factory.mktemp("local") / "s"
    res = run_study(study_file, out, workers=2, log=lambda *a: None)
    return res, out


def test_local_cluster_study_matches_plain_runs(local_study, plain_runs, study_file):
    res, out = local_study
    assert res["done"] == 2 and not res["failed"]
    rows = read_table(out / "table.csv")
    _assert_same_as_plain(rows, plain_runs)
    import pyarrow.parquet as pq

    assert pq.read_table(out / "table.parquet").to_pylist()[1]["effective_bars"] == rows[1]["effective_bars"]
    for f in ("sensitivity.csv", "provenance.json", "outputs_vs_factors.png", "study.json"):
        assert (out / f).is_file(), f
    assert json.loads((out / "provenance.json").read_text())["cpu"]
    # a second call finds every run finished: nothing runs, the same table
    from femurbook.pipeline.study import run_study

    again = run_study(study_file, out, workers=2, log=lambda *a: None)
    assert again["skipped"] == 2 and again["done"] == 2
    _same_tables(read_table(out / "table.csv"), rows)


def test_without_dask_a_study_runs_on_a_local_pool(study_file, plain_runs, tmp_path, monkeypatch):
    """Dask missing: the same study on the standard library's process pool gives the plain runs' table,
    and a remote scheduler is refused before anything is written."""
    from femurbook.pipeline.study import run_study, runner

    monkeypatch.setattr(runner, "dask_installed", lambda: False)
    out = tmp_path / "pool"
    with pytest.raises(StudyError, match="needs Dask"):
        run_study(study_file, out, scheduler="tcp://127.0.0.1:8786", log=lambda *a: None)
    assert not out.exists()
    lines = []
    res = run_study(study_file, out, workers=2, log=lines.append)
    assert res["done"] == 2 and not res["failed"]
    assert any("local pool of 2 worker processes" in line for line in lines)
    _assert_same_as_plain(read_table(out / "table.csv"), plain_runs)


def _env():
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parent.parent)
    env["PYTHONPATH"] = root + os.pathsep + env.get("PYTHONPATH", "")
    return env


def test_kill_and_restart_finishes_with_the_same_table(study_file, local_study, tmp_path):
    out = tmp_path / "s"
    cmd = [sys.executable, "-m", "femurbook.cli", "study", str(study_file), "--out", str(out), "--workers", "1"]
    p = subprocess.Popen(cmd, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 300
        # kill the study (and its worker) while the second run is between checkpoints
        while not ((out / "run-000" / "summary.json").is_file() and (out / "run-001" / "checkpoint.npz").is_file()):
            assert p.poll() is None, "the study ended before it could be killed"
            assert time.monotonic() < deadline
            time.sleep(0.05)
        os.killpg(p.pid, signal.SIGKILL)
        p.wait(30)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    assert not (out / "run-001" / "summary.json").exists()
    from femurbook.method.adaptation import read_checkpoint

    stopped_at = read_checkpoint(out / "run-001" / "checkpoint.npz").iterations
    r = subprocess.run(cmd, env=_env(), capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "1 already finished, 1 to run" in r.stdout
    assert stopped_at < QUICK["max_iter"]
    assert (out / "run-001" / "log.txt").read_text().count("model: ") == 2   # two sessions in one folder
    _same_tables(read_table(out / "table.csv"), read_table(local_study[1] / "table.csv"))


def test_a_failing_run_is_recorded_and_the_others_finish(tmp_path, plain_runs):
    from femurbook.cli import main

    (tmp_path / "broken.stl").write_text("solid broken\nthis is not a triangle\nendsolid broken\n")
    f = tmp_path / "oat.toml"
    f.write_text(_toml(_study({"surface": ["broken.stl"], "target_strain": [1350e-6]}, design="one-at-a-time")))
    rc = main(["study", str(f), "--out", str(tmp_path / "s"), "--workers", "2"])
    assert rc == 1                                       # some run failed
    rows = read_table(tmp_path / "s" / "table.csv")
    assert [r["state"] for r in rows] == ["done", "failed", "done"]
    assert "broken.stl" in rows[1]["surface"] and rows[1]["error"]
    assert math.isnan(rows[1]["effective_bars"])
    assert rows[2]["effective_bars"] == plain_runs[1350e-6]["effective_bars"]
    status = json.loads((tmp_path / "s" / "run-001" / "status.json").read_text())
    assert status["state"] == "failed" and "Traceback" in status["traceback"]


def test_the_same_study_on_an_external_scheduler(study_file, local_study, tmp_path):
    """``dask scheduler`` and ``dask worker`` on 127.0.0.1, started here, as on a cluster."""
    from femurbook.cli import main

    sched_file = tmp_path / "scheduler.json"
    procs = []
    try:
        procs.append(subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1", "--port", "0",
                                       "--no-dashboard", "--scheduler-file", str(sched_file)], env=_env(),
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        deadline = time.monotonic() + 60
        while not sched_file.is_file() or not sched_file.read_text().strip():
            assert procs[0].poll() is None and time.monotonic() < deadline, "dask scheduler did not start"
            time.sleep(0.2)
        time.sleep(0.2)
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        procs.append(subprocess.Popen([sys.executable, "-m", "dask", "worker", address, "--nthreads", "1",
                                       "--nworkers", "1", "--no-dashboard", "--host", "127.0.0.1"], env=_env(),
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        rc = main(["study", str(study_file), "--out", str(tmp_path / "s"), "--scheduler", address])
        assert rc == 0
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(20)
            except subprocess.TimeoutExpired:
                p.kill()
    _same_tables(read_table(tmp_path / "s" / "table.csv"), read_table(local_study[1] / "table.csv"))
    assert json.loads((tmp_path / "s" / "provenance.json").read_text())["scheduler"] == address


def test_restart_refuses_another_studys_folder(study_file, local_study, tmp_path):
    from femurbook.pipeline.study import prepare_study_folder

    other = parse_study(_study({"target_strain": [1200e-6]}), source="other.toml")
    with pytest.raises(StudyError, match="holds another study"):
        prepare_study_folder(other, local_study[1])
    assert len(collect(load_study(study_file), local_study[1])) == 2


def test_progress_line_counts_and_eta():
    from femurbook.pipeline.study.runner import _progress

    assert _progress(8, 0, 2, 0, 8, [], 2, 0.0) == "runs: 0/8 done, 2 running, 0 failed, ETA after the first run"
    # 4 runs left at a mean of 70 s, 50 s already spent on the running ones, 2 workers: (280 - 50) / 2 = 115 s
    assert _progress(8, 3, 2, 1, 4, [60.0, 80.0], 2, 50.0) == "runs: 3/8 done, 2 running, 1 failed, ETA 2 min"
    assert _progress(8, 7, 1, 0, 1, [60.0], 2, 100.0).endswith("ETA 0 s")


def test_cli_refuses_bad_arguments(study_file, capsys):
    from femurbook.cli import main

    assert main(["study", str(study_file), "--workers", "0"]) == 2
    assert "--workers must be at least 1" in capsys.readouterr().err
    assert main(["study", str(study_file), "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"]) == 2
    assert main(["study", str(study_file) + ".missing"]) == 2
    assert "no study file" in capsys.readouterr().err


def test_calcar_thickness_is_the_area_weighted_mean_of_the_medial_region():
    from femurbook.pipeline.study import calcar_thickness

    def tri(cx, cz, size):   # a right triangle in the x-z plane, area size²/2, centroid (cx, 0, cz)
        return np.array([[cx - size / 3, 0, cz - size / 3], [cx + 2 * size / 3, 0, cz - size / 3],
                         [cx - size / 3, 0, cz + 2 * size / 3]])

    lm = {"head_centre": np.zeros(3), "head_radius": 10.0, "shaft_point": np.array([-20.0, 0.0, -60.0])}
    # in the region (medial of x = -20, 15 to 30 mm below the head centre): areas 0.5 and 4.5 mm²
    # out: lateral of the shaft axis; in the head; too far down the shaft
    pieces = [tri(-10, -20, 1.0), tri(-5, -25, 3.0), tri(-30, -20, 1.0), tri(0, -5, 1.0), tri(-10, -40, 1.0)]
    thickness = np.array([2.0, 4.0, 9.0, 9.0, 9.0])
    nodes = np.vstack(pieces)
    shells = np.arange(len(nodes)).reshape(-1, 3)
    assert calcar_thickness(nodes, shells, thickness, lm) == pytest.approx((0.5 * 2 + 4.5 * 4) / 5.0)


def test_the_table_is_written_atomically(tmp_path, monkeypatch):
    """table.csv round-trips every float exactly, table.parquet holds the same rows, and a write that
    fails (here: a full disk while writing the Parquet file) is named as such and leaves the previous
    table.parquet complete, with no temporary file behind."""
    import errno

    import pyarrow.parquet as pq

    from femurbook.io import OutputError
    from femurbook.pipeline.study.table import write_table

    rows = [{"run": "run-000", "state": "done", "target_strain": 1150e-6, "effective_bars": 0.1 + 0.2},
            {"run": "run-001", "state": "failed", "target_strain": 1350e-6, "effective_bars": float("nan")}]
    write_table(rows, tmp_path)
    back = read_table(tmp_path / "table.csv")
    assert back[0] == rows[0] and back[1]["target_strain"] == rows[1]["target_strain"]
    assert math.isnan(back[1]["effective_bars"])
    assert pq.read_table(tmp_path / "table.parquet").to_pylist()[0] == rows[0]
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}

    def full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(pq, "write_table", full)
    with pytest.raises(OutputError, match="the disk is full"):
        write_table([dict(rows[0], effective_bars=7.0)], tmp_path)
    assert (tmp_path / "table.parquet").read_bytes() == before["table.parquet"]
    assert not list(tmp_path.glob(".*.tmp"))
