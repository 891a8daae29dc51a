"""Faults a run must survive: kills, Ctrl-C, a full disk, a second run, damaged files.

The kill and resume tests run ``femurbook run --quick --max-iter 8`` in subprocesses (a
few seconds each once the quick model is cached) and compare every array of the
resumed run with an uninterrupted one, bit for bit. The disk-full test needs to mount a
small tmpfs (root on Linux); elsewhere it is skipped with the reason.
"""
import json
import os
import re
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import femurbook.cli as cli
import femurbook.pipeline.run as pipeline_run
from _toy_femur import ToyFemur
from femurbook import FemurbookError, Structure
from femurbook.errors import CheckpointError, MechanismError
from femurbook.femur import model as femur
from femurbook import io
from femurbook.femur import meshing
from femurbook.method.adaptation import TIMING_COLUMNS, AdaptationResult, read_checkpoint

ROOT = Path(__file__).resolve().parents[1]
RUN = ["run", "--quick", "--max-iter", "8", "--no-progress", "--no-figures"]
#: femurbook run's command line with a fault planted: SIGKILL inside the n-th atomic write of a file
KILL_IN_WRITE = """
import os, signal, sys
import femurbook.io as io
name, nth = sys.argv[1], int(sys.argv[2])
seen = [0]
real = io._fsync
def fsync(fh):
    if os.path.basename(fh.name).startswith("." + name + "."):
        seen[0] += 1
        if seen[0] == nth:  # the temporary file is written, not yet fsynced nor renamed
            os.kill(os.getpid(), signal.SIGKILL)
    real(fh)
io._fsync = fsync
from femurbook.cli import main
sys.exit(main(sys.argv[3:]))
"""

#: the same, pausing inside the n-th write of a file until the file named by argv[3] exists
PAUSE_IN_WRITE = KILL_IN_WRITE.replace(
    "os.kill(os.getpid(), signal.SIGKILL)", "open(sys.argv[3] + '.paused', 'w').close()\n"
    "            while not os.path.exists(sys.argv[3]): __import__('time').sleep(0.05)"
).replace("main(sys.argv[3:])", "main(sys.argv[4:])")

#: femurbook run's command line held in its n-th solve (a long solve) after touching the file argv[1]
HOLD_IN_SOLVE = """
import os, sys, time
import femurbook.fe.structure as st
real, count, nth = st.Structure.solve, [0], int(sys.argv[2])
def solve(self):
    count[0] += 1
    if count[0] == nth:
        open(sys.argv[1], "w").close()
        while True:
            time.sleep(0.05)
    return real(self)
st.Structure.solve = solve
from femurbook.cli import main
sys.exit(main(sys.argv[3:]))
"""


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    e = dict(os.environ)
    e["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), e.get("PYTHONPATH", "")) if p)
    e["FEMURBOOK_CACHE"] = str(tmp_path_factory.mktemp("cache"))
    e["MPLBACKEND"] = "Agg"
    return e


def femurbook(args, env, **kw):
    return subprocess.run([sys.executable, "-m", "femurbook.cli", *map(str, args)], env=env, capture_output=True,
                          text=True, timeout=600, **kw)


def _default_sigint():
    # A test runner started in the background of a non-interactive shell inherits SIGINT
    # ignored, and so would every child: give the child the default a user's terminal gives.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start(args, env, code=None):
    cmd = [sys.executable, "-m", "femurbook.cli"] if code is None else [sys.executable, "-c", code]
    return subprocess.Popen([*cmd, *map(str, args)], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=_default_sigint)


def wait_for(pred, proc, timeout=300):
    t = time.time()
    while not pred():
        if proc.poll() is not None:
            raise AssertionError(f"the run ended (rc {proc.returncode}) first: {proc.stderr.read()}")
        if time.time() - t > timeout:
            raise AssertionError("timed out")
        time.sleep(0.05)


def solved(out):
    """Iterations solved in out's checkpoint (-1: none yet)."""
    try:
        return len(read_checkpoint(Path(out) / "checkpoint.npz").history["iteration"]) - 1
    except Exception:
        return -1


def arrays(out):
    """Everything deterministic a run wrote: result arrays, history without timings, summary."""
    res = AdaptationResult.load(Path(out) / "converged.npz")
    a = {"bar_sections": res.bar_sections, "shell_sections": res.shell_sections, "bar_strain": res.bar_strain,
         "shell_strain": res.shell_strain, "converged": np.array(res.converged)}
    a.update({f"history_{k}": v for k, v in res.history.items() if k not in TIMING_COLUMNS})
    s = json.loads((Path(out) / "summary.json").read_text())
    for k in ("wall_time_s", "build_time_s", "adaptation_time_s", "adaptation_time_this_session_s",
              "mean_solve_time_s", "time_split_s", "model_info", "figures"):
        s.pop(k, None)
    a["summary"] = np.array(json.dumps(s, sort_keys=True))
    return a


def assert_identical(out, ref):
    got, want = arrays(out), arrays(ref)
    assert got.keys() == want.keys()
    for k in want:
        assert got[k].dtype == want[k].dtype and np.array_equal(got[k], want[k], equal_nan=got[k].dtype.kind == "f"), k
    assert not list(Path(out).glob(".*.tmp")) and not (Path(out) / io.LOCK_NAME).exists()


@pytest.fixture(scope="module")
def reference(tmp_path_factory, env):
    out = tmp_path_factory.mktemp("ref") / "R"
    run = femurbook([*RUN, "--out", out], env)
    assert run.returncode == 0, run.stderr
    return out


# ----------------------------------------------------------------------------- kills and resume
def test_sigkill_at_three_points_then_resume_is_bit_identical(tmp_path, env, reference):
    # 1. while iterating: killed during the solve of iteration 4
    a, held = tmp_path / "a", tmp_path / "held"
    p = start([held, 5, *RUN, "--out", a], env, code=HOLD_IN_SOLVE)
    wait_for(held.exists, p)
    p.send_signal(signal.SIGKILL)
    p.wait()
    assert p.returncode == -signal.SIGKILL and solved(a) == 3
    # 2. inside the checkpoint write of iteration 6 (its 7th write)
    b = tmp_path / "b"
    p = start(["checkpoint.npz", 7, *RUN, "--out", b], env, code=KILL_IN_WRITE)
    p.wait(timeout=600)
    assert p.returncode == -signal.SIGKILL
    stale = list(b.glob(".checkpoint.npz.*.tmp"))
    assert len(stale) == 1 and stale[0].stat().st_size > 0  # killed mid-write: a half-done temporary file
    assert solved(b) == 5  # the checkpoint itself is the previous, complete one
    # 3. after convergence, while writing the results (inside the VTU write)
    c = tmp_path / "c"
    p = start(["converged.vtu", 1, *RUN, "--out", c], env, code=KILL_IN_WRITE)
    p.wait(timeout=600)
    assert p.returncode == -signal.SIGKILL and solved(c) == 8 and not (c / "summary.json").exists()

    for out in (a, b, c):
        assert solved(out) >= 3
        run = femurbook([*RUN, "--out", out, "--resume"], env)
        assert run.returncode == 0, run.stderr
        assert_identical(out, reference)  # also: no temporary file left (b's was cleaned), no lock
        if out == b:
            assert f"removed 1 temporary file(s) left by an interrupted run: {stale[0].name}" in run.stdout


def test_ctrl_c_after_an_uncached_build_says_where_to_resume(tmp_path, env):
    # edge 10 mm is not a shipped model: with an empty cache the build meshes with gmsh in
    # this process, which used to leave SIGINT at the default action (death, no message)
    env = dict(env, FEMURBOOK_CACHE=str(tmp_path / "empty-cache"))
    out = tmp_path / "R"
    args = ["run", "--edge", "10", "--max-iter", "5", "--no-progress", "--no-figures", "--out", out]
    held = tmp_path / "held"
    p = start([held, 4, *args], env, code=HOLD_IN_SOLVE)  # Ctrl-C arrives during the solve of iteration 3
    wait_for(held.exists, p)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    assert solved(out) == 2
    assert f"interrupted after iteration 2; continue with: femurbook run --resume --out {out}" in err
    assert "Traceback" not in err and not (out / io.LOCK_NAME).exists()
    ck = read_checkpoint(out / "checkpoint.npz")
    assert not np.isnan(ck.history["checkpoint_time_s"]).any()  # the last write's time was recorded too
    run = femurbook([*args, "--resume"], env)
    assert run.returncode == 0, run.stderr
    assert AdaptationResult.load(out / "converged.npz").iterations == 5


# ----------------------------------------------------------------------------- a second run
def test_a_second_run_on_the_same_folder_is_refused_with_the_first_ones_pid(tmp_path, env):
    out, release = tmp_path / "R", tmp_path / "release"
    # the first run is held inside its checkpoint write of iteration 2 while the others try
    first = start(["checkpoint.npz", 3, release, *RUN, "--out", out], env, code=PAUSE_IN_WRITE)
    wait_for(lambda: Path(f"{release}.paused").exists(), first)
    for extra in ([], ["--force"], ["--resume"]):
        second = femurbook(["run", "--edge", "10", "--no-progress", "--out", out, *extra], env)
        assert second.returncode == 2
        assert f"another femurbook run (PID {first.pid}) is writing to" in second.stderr
    release.touch()
    _, err = first.communicate(timeout=600)
    assert first.returncode == 0, err
    info = json.loads((out / "run.json").read_text())
    assert info["quick"] is True and info["edge"] is None  # run.json describes the run that wrote the folder
    assert not (out / io.LOCK_NAME).exists()


# ----------------------------------------------------------------------------- a full disk
@pytest.fixture
def small_disk(tmp_path):
    mnt = tmp_path / "disk"
    mnt.mkdir()
    if sys.platform != "linux":
        pytest.skip("mounting a small tmpfs is done on Linux only")
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2200k", "tmpfs", str(mnt)], capture_output=True,
                       text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here (needs root): {r.stderr.strip()}")
    yield mnt
    subprocess.run(["umount", str(mnt)], check=True)


def test_a_full_disk_is_a_clear_error_and_resume_finishes(small_disk, env, reference):
    out = small_disk / "R"
    args = ["run", "--quick", "--max-iter", "8", "--no-progress", "--no-3d", "--out", out]
    run = femurbook(args, env)
    assert run.returncode == 2, run.stderr
    assert "femurbook: error: the disk is full: could not write" in run.stderr and "Traceback" not in run.stderr
    files = [p for p in out.iterdir()]
    assert all(p.stat().st_size > 0 for p in files), [p.name for p in files]  # no 0-byte figure or file
    assert not list(out.glob(".*.tmp")) and not (out / io.LOCK_NAME).exists()
    before = solved(out)
    assert before >= 0  # the checkpoint stayed valid
    subprocess.run(["mount", "-o", "remount,size=20m", str(small_disk)], check=True)
    run = femurbook([*args, "--resume"], env)
    assert run.returncode == 0, run.stderr
    assert_identical(out, reference)
    for name in ("convergence.png", "fig5_coronal_slices.png", "cortical_thickness.png"):
        assert (out / name).stat().st_size > 1000


# ----------------------------------------------------------------------------- the model cache
def test_a_damaged_model_cache_is_rebuilt_with_a_notice(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("FEMURBOOK_CACHE", str(tmp_path))
    good = femur.build_model(edge=20.0)
    (entry,) = tmp_path.glob("femur-*.npz")
    pristine = entry.read_bytes()
    capsys.readouterr()
    damages = {
        "truncated": pristine[: len(pristine) // 2],
        "flipped bytes": pristine[:5000] + bytes(b ^ 0xFF for b in pristine[5000:5064]) + pristine[5064:],
    }
    for what, data in damages.items():
        entry.write_bytes(data)
        again = femur.build_model(edge=20.0)  # was a raw zipfile.BadZipFile that did not name the file
        err = capsys.readouterr().err
        assert str(entry) in err and "rebuilding the cached model" in err and err.count("\n") == 1, what
        assert not again.info["cached"] and np.array_equal(again.nodes, good.nodes), what
        assert femur.build_model(edge=20.0).info["cached"]  # the rebuilt entry is sound
    # a valid file whose content was changed: only the stored hash can tell
    with np.load(entry) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["load_forces"] = arrays["load_forces"] * 2.0
    np.savez_compressed(entry, **arrays)
    again = femur.build_model(edge=20.0)
    assert "does not match its hash" in capsys.readouterr().err
    assert np.array_equal(again.load_forces, good.load_forces)


# ----------------------------------------------------------------------------- gmsh and SIGINT
def test_sigint_handler_survives_every_gmsh_session():
    from femurbook.plane import domains, mesh2d

    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:  # runner started with SIGINT ignored (a background job)
        signal.signal(signal.SIGINT, signal.default_int_handler)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    u = np.linspace(0, np.pi, 9)[1:-1]
    w = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    uu, ww = np.meshgrid(u, w)
    pts = np.vstack([[0, 0, 30.0], np.column_stack([30 * np.sin(uu.ravel()) * np.cos(ww.ravel()),
                                                    30 * np.sin(uu.ravel()) * np.sin(ww.ravel()),
                                                    30 * np.cos(uu.ravel())]), [0, 0, -30.0]])
    from scipy.spatial import ConvexHull

    from femurbook.femur.surface import orient_outward

    mesh = meshing.tet_mesh(*orient_outward(pts, ConvexHull(pts).simplices), edge=10.0)
    assert len(mesh.tets) > 0
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # was SIG_DFL (0) after gmsh
    mesh2d.mesh_domain(domains.crane_domain(), 8.0)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    with pytest.raises(RuntimeError, match="a failure inside the session"):
        with meshing.gmsh_session("failing"):
            raise RuntimeError("a failure inside the session")
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    from femurbook.femur.meshing import load_gmsh
    gmsh = load_gmsh()

    assert not gmsh.isInitialized()


# ----------------------------------------------------------------------------- wrong answers accepted
def test_structure_keeps_its_own_copy_of_the_nodes():
    nodes = np.array([[0.0, 0, 0], [100.0, 0, 0]])
    s = Structure(nodes)
    s.add_bars([[0, 1]], area=10.0, E=200000.0)
    s.fix([0], "all")
    s.fix([1], "y z")
    s.add_load([1], [1000.0, 0, 0])
    nodes[1, 0] = 200.0  # the caller's array changes afterwards
    assert s.bar_length[0] == 100.0
    assert s.solve().displacement[1, 0] == pytest.approx(1000.0 * 100.0 / (200000.0 * 10.0), rel=1e-12)
    with pytest.raises(ValueError, match="read-only"):
        s.nodes[1, 0] = 300.0  # read-only: the solve could not see such a change


def test_a_shell_given_twice_is_refused_not_counted_twice():
    s = Structure(np.array([[0.0, 0, 0], [100.0, 0, 0], [0.0, 100, 0]]))
    with pytest.raises(FemurbookError, match="duplicate shell"):
        s.add_shells([[0, 1, 2], [0, 1, 2]], thickness=1.0)
    assert len(s.shells) == 0


# ----------------------------------------------------------------------------- resume details
def _toy_run(out, **kw):
    logs = []
    pipeline_run.run_femur(out, model=ToyFemur(), progress=False, make_figures=False, log=logs.append, **kw)
    return "\n".join(logs)


def test_resume_with_a_higher_limit_updates_run_json_and_times_every_checkpoint(tmp_path):
    out = tmp_path / "R"
    _toy_run(out, max_iter=3)
    assert json.loads((out / "run.json").read_text())["parameters"]["max_iterations"] == 3
    ck = read_checkpoint(out / "checkpoint.npz")
    assert not np.isnan(ck.history["checkpoint_time_s"]).any()  # was NaN in the last row, kept at a resume
    _toy_run(out, max_iter=6, resume=True)
    assert json.loads((out / "run.json").read_text())["parameters"]["max_iterations"] == 6  # was 3
    res = AdaptationResult.load(out / "converged.npz")
    assert res.iterations == 6 and not np.isnan(res.history["checkpoint_time_s"]).any()


def test_resume_without_a_checkpoint_says_it_starts_afresh(tmp_path):
    log = _toy_run(tmp_path / "R", max_iter=2, resume=True)
    assert "no checkpoint in" in log and "starting a fresh run" in log


def test_force_after_a_corrupted_checkpoint_starts_afresh(tmp_path):
    out = tmp_path / "R"
    _toy_run(out, max_iter=2)
    (out / "checkpoint.npz").write_bytes(b"garbage")
    with pytest.raises(CheckpointError, match="--force starts afresh"):
        _toy_run(out, resume=True)
    _toy_run(out, max_iter=2, force=True)  # the advice given is accepted
    assert read_checkpoint(out / "checkpoint.npz").iterations == 2


def test_force_replaces_every_old_file_once_it_has_new_results(tmp_path):
    out = tmp_path / "R"
    pipeline_run.run_femur(out, model=ToyFemur(), max_iter=2, progress=False, log=lambda *a: None)
    assert (out / "convergence.png").exists()
    seen = {}
    real = pipeline_run.adapt

    def watching(*a, on_checkpoint=None, **kw):
        def hook(i):
            if i == 0:
                seen["before"] = (out / "convergence.png").exists()
            on_checkpoint(i)
            if i == 0:
                seen["after"] = (out / "convergence.png").exists()
        return real(*a, on_checkpoint=hook, **kw)

    pipeline_run.adapt = watching
    try:
        pipeline_run.run_femur(out, model=ToyFemur(), max_iter=2, force=True, progress=False, make_figures=False,
                      log=lambda *a: None)
    finally:
        pipeline_run.adapt = real
    assert seen == {"before": True, "after": False}  # old results kept until the first new checkpoint
    assert not list(out.glob("*.png"))


def test_an_early_error_leaves_no_empty_folder(tmp_path):
    def unsupported():
        m = ToyFemur()
        m.fixed = m.fixed[:0]
        return m

    with pytest.raises(MechanismError, match="mechanism"):
        pipeline_run.run_femur(tmp_path / "new" / "R", model=unsupported(), progress=False, log=lambda *a: None)
    assert not (tmp_path / "new").exists()  # neither R nor the folder made for it


# ----------------------------------------------------------------------------- femurbook.io
def test_atomic_write_keeps_the_old_file_when_a_write_fails(tmp_path):
    p = tmp_path / "a.txt"
    io.atomic_write(p, "old")

    def failing(tmp):
        Path(tmp).write_text("half")
        raise OSError(28, "No space left on device")

    with pytest.raises(io.OutputError, match="the disk is full"):
        io.atomic_write(p, failing)
    assert p.read_text() == "old" and sorted(q.name for q in tmp_path.iterdir()) == ["a.txt"]
    io.atomic_write(tmp_path / "b.bin", b"\x00\x01")
    io.atomic_write(tmp_path / "c.npz", {"x": np.arange(3)})
    with np.load(tmp_path / "c.npz") as z:
        assert np.array_equal(z["x"], np.arange(3))
    import matplotlib.pyplot as plt

    fig = plt.figure()
    io.atomic_write(tmp_path / "d.png", fig, dpi=50)
    plt.close(fig)
    assert (tmp_path / "d.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _dead_pid():
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    return dead.pid


def test_stale_temporaries_of_dead_processes_only_are_removed(tmp_path):
    dead = _dead_pid()
    ours = tmp_path / f".checkpoint.npz.femurbook-{dead}.tmp"  # as atomic_write names them
    assert io.temporary_name(tmp_path / "checkpoint.npz").name == f".checkpoint.npz.femurbook-{os.getpid()}.tmp"
    ours.write_bytes(b"half")
    mine = io.temporary_name(tmp_path / "summary.json")
    mine.write_text("{")
    users = {".thesis.2024.tmp": b"a thesis", f".notes.txt.{dead}.tmp": b"notes", "notes.tmp": b"a user's file",
             f".femurbook.{dead}.tmp": b"not ours either", f".x.femurbook-{dead}.tmp.bak": b"a backup"}
    for name, data in users.items():
        (tmp_path / name).write_bytes(data)
    assert io.clean_stale_temporaries(tmp_path) == [ours.name]
    assert mine.exists() and all((tmp_path / n).read_bytes() == d for n, d in users.items())


def test_a_run_and_the_model_cache_never_remove_a_users_temporary_looking_files(tmp_path, monkeypatch):
    # guards against: "removed 2 temporary file(s) left by an interrupted run", the user's thesis and notes among them
    dead = _dead_pid()
    users = {".thesis.2024.tmp": b"my thesis", f".notes.txt.{dead}.tmp": b"my notes"}
    out, cache = tmp_path / "mydocs", tmp_path / "cache"
    for folder in (out, cache):
        folder.mkdir()
        for name, data in users.items():
            (folder / name).write_bytes(data)
    log = _toy_run(out, max_iter=1)
    assert "removed" not in log
    monkeypatch.setenv("FEMURBOOK_CACHE", str(cache))
    femur.build_model(edge=20.0)  # a build that saves into the cache cleans its stale temporaries
    for folder in (out, cache):
        assert {n: (folder / n).read_bytes() for n in users} == users, folder


def test_the_lock_of_a_dead_run_does_not_block(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    out = tmp_path / "R"
    out.mkdir()
    (out / io.LOCK_NAME).write_text(f"{dead.pid}\n")  # as a killed run leaves it
    assert io.lock_holder(out) is None
    _toy_run(out, max_iter=1)
    assert not (out / io.LOCK_NAME).exists() and (out / "summary.json").exists()


# ----------------------------------------------------------------------------- the model cache: whose entry
def test_a_cache_entry_of_other_inputs_under_this_name_is_rebuilt(tmp_path, monkeypatch, capsys):
    # guards against: build_model(edge=12.5) returned the edge-13 model, info edge 13.0 and cached True
    monkeypatch.setenv("FEMURBOOK_CACHE", str(tmp_path))
    coarse = femur.build_model(edge=20.0)
    (entry,) = tmp_path.glob("femur-*.npz")
    spec = femur.model_spec(19.0, None, "mm", "left", {})
    from femurbook.femur import cache

    wrong = tmp_path / f"femur-{cache.cache_key(spec)}.npz"
    wrong.write_bytes(entry.read_bytes())  # a sound entry, of edge 20, under the name of edge 19
    capsys.readouterr()
    got = femur.build_model(edge=19.0)
    err = capsys.readouterr().err
    assert f"cached model {wrong} holds a model of other inputs than its name stands for (edge 20 mm, not 19 mm)" in err
    assert err.count("\n") == 1 and "rebuilding the cached model" in err
    assert got.info["edge"] == 19.0 and got.info["cached"] is False and len(got.nodes) != len(coarse.nodes)
    again = femur.build_model(edge=19.0)  # the rebuilt entry is this edge's own
    assert again.info["cached"] is True and np.array_equal(again.nodes, got.nodes)
    assert "cache_key" not in again.info


# ----------------------------------------------------------------------------- gmsh that cannot load
#: femurbook with gmsh failing to load as on a server without libGLU (the import raises OSError)
NO_GMSH = """
import sys
class NoGmsh:
    def find_spec(self, name, path=None, target=None):
        if name == "gmsh":
            raise OSError("libGLU.so.1: cannot open shared object file: No such file or directory")
sys.meta_path.insert(0, NoGmsh())
from femurbook.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_without_gmsh_cached_models_run_and_meshing_is_a_one_line_error(tmp_path, env):
    # guards against: a traceback from `import gmsh` inside cache.py, even for a model already cached
    env = dict(env, FEMURBOOK_CACHE=str(tmp_path / "cache"))
    warm = subprocess.run([sys.executable, "-c", "from femurbook.femur import model; model.build_model(edge=20.0)"],
                          env=env, capture_output=True, text=True, timeout=600)
    assert warm.returncode == 0, warm.stderr
    args = ["run", "--max-iter", "1", "--no-progress", "--no-figures"]
    cached = start([*args, "--edge", "20", "--out", tmp_path / "a"], env, code=NO_GMSH)
    _, err = cached.communicate(timeout=600)
    assert cached.returncode == 0, err
    assert json.loads((tmp_path / "a" / "summary.json").read_text())["model_info"]["cached"] is True
    fresh = start([*args, "--edge", "19", "--out", tmp_path / "b"], env, code=NO_GMSH)
    _, err = fresh.communicate(timeout=600)
    assert fresh.returncode == 2 and "Traceback" not in err and err.count("\n") == 1, err
    assert err.startswith("femurbook: error: gmsh cannot be loaded (libGLU.so.1: cannot open shared object file")
    assert "sudo apt-get install libglu1-mesa" in err and not (tmp_path / "b").exists()


# ----------------------------------------------------------------------------- interrupted runs: the hint
def _interrupt_after(monkeypatch, iteration, before_record=False):
    """Ctrl-C in the next run just after its checkpoint of ``iteration`` (``before_record``: between
    writing that checkpoint and recording it in run.json, as when Ctrl-C meets the first checkpoint)."""
    real = pipeline_run.adapt

    def adapt(*a, on_checkpoint=None, **kw):
        def hook(i):
            if before_record and i == iteration:
                raise KeyboardInterrupt
            on_checkpoint(i)
            if i == iteration:
                raise KeyboardInterrupt
        return real(*a, on_checkpoint=hook, **kw)

    monkeypatch.setattr(pipeline_run, "adapt", adapt)
    return lambda: monkeypatch.setattr(pipeline_run, "adapt", real)


def _cli(argv, capsys):
    rc = cli.main(argv)
    return rc, capsys.readouterr().err


def test_the_resume_hint_is_the_exact_command_that_continues_the_run(tmp_path, monkeypatch, capsys):
    # guards against: "continue with --resume (femurbook run --resume --out dossier été/r3)": the run's --max-iter
    # dropped (following it ran to 100 iterations) and the path not quoted
    monkeypatch.setattr(pipeline_run, "build_femur", lambda edge=None, quick=False: ToyFemur())
    out = tmp_path / "dossier été" / "r3"
    undo = _interrupt_after(monkeypatch, 2)
    rc, err = _cli(["run", "--max-iter", "4", "--no-progress", "--no-figures", "--out", str(out)], capsys)
    undo()
    assert rc == 130 and "Traceback" not in err
    hint = err.split("continue with: ", 1)[1].strip()
    assert hint == f"femurbook run --resume --out '{out}' --max-iter 4 --no-progress --no-figures"
    assert json.loads((out / "run.json").read_text())["options"]["max_iter"] == 4
    argv = shlex.split(hint)
    assert argv[0] == "femurbook"
    rc, err = _cli(argv[1:], capsys)
    assert rc == 0, err
    ref = tmp_path / "ref"
    pipeline_run.run_femur(ref, model=ToyFemur(), max_iter=4, progress=False, make_figures=False, log=lambda *a: None)
    assert_identical(out, ref)
    # the options come from run.json: the same continuation without --max-iter stops at 4 as well
    rc, err = _cli(["run", "--resume", "--out", str(out), "--no-progress", "--no-figures"], capsys)
    assert rc == 0 and AdaptationResult.load(out / "converged.npz").iterations == 4


def test_resume_reads_the_runs_options_from_run_json(tmp_path, monkeypatch, capsys):
    # guards against: `--resume` without the run's --quick built the paper-scale model, then advised --force
    seen = []
    monkeypatch.setattr(pipeline_run, "build_femur", lambda edge=None, quick=False: seen.append((edge, quick))
                        or ToyFemur())
    out = tmp_path / "R"
    undo = _interrupt_after(monkeypatch, 1)
    assert _cli(["run", "--edge", "12", "--max-iter", "3", "--no-progress", "--no-figures", "--out", str(out)],
                capsys)[0] == 130
    undo()
    rc, err = _cli(["run", "--resume", "--out", str(out), "--no-progress", "--no-figures"], capsys)
    assert rc == 0, err
    assert seen == [(12.0, False), (12.0, False)]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["edge_mm"] == 12.0 and summary["iterations"] == 3
    rc, err = _cli(["run", "--resume", "--edge", "9", "--out", str(out), "--no-progress"], capsys)
    assert rc == 2 and "it was started with --edge 12, not --edge 9; nothing was changed" in err


def test_resume_with_a_lower_max_iter_computes_nothing_beyond_it(tmp_path, monkeypatch):
    # guards against: --resume --max-iter 2 on a checkpoint at iteration 2 computed iteration 3
    out = tmp_path / "R"
    undo = _interrupt_after(monkeypatch, 2)
    with pytest.raises(pipeline_run.RunInterrupted, match="interrupted after iteration 2 in") as info:
        _toy_run(out, max_iter=6)
    undo()
    assert info.value.iteration == 2
    ck = read_checkpoint(out / "checkpoint.npz")
    assert len(ck.bar_sections) == 4  # the state of iteration 3 is already computed, not yet solved
    log = _toy_run(out, max_iter=2, resume=True)
    res = AdaptationResult.load(out / "converged.npz")
    assert res.iterations == 2 and len(res.history["iteration"]) == 3
    assert "stopped at the maximum of 2 iterations" in log and "--max-iter above 2 continues it" in log
    with pytest.raises(FemurbookError, match="has done 2 iterations already, more than --max-iter 1"):
        _toy_run(out, max_iter=1, resume=True)


def test_ctrl_c_as_the_first_checkpoint_appears_keeps_it_and_says_so(tmp_path, monkeypatch, capsys):
    # guards against: "interrupted before the first iteration was saved" while the checkpoint held iteration 0
    # and run.json was missing
    monkeypatch.setattr(pipeline_run, "build_femur", lambda edge=None, quick=False: ToyFemur())
    out = tmp_path / "R"
    undo = _interrupt_after(monkeypatch, 0, before_record=True)
    rc, err = _cli(["run", "--max-iter", "3", "--no-progress", "--no-figures", "--out", str(out)], capsys)
    undo()
    assert rc == 130 and "interrupted after iteration 0; continue with: femurbook run --resume" in err
    assert solved(out) == 0 and json.loads((out / "run.json").read_text())["options"]["max_iter"] == 3
    rc, err = _cli(["run", "--resume", "--out", str(out), "--no-progress", "--no-figures"], capsys)
    assert rc == 0, err


def test_ctrl_c_before_the_first_checkpoint_repeats_the_command(tmp_path, monkeypatch, capsys):
    def stopped(edge=None, quick=False):
        raise KeyboardInterrupt

    monkeypatch.setattr(pipeline_run, "build_femur", stopped)
    (tmp_path / "a b").mkdir()
    argv = ["run", "--edge", "12", "--no-progress", "--out", str(tmp_path / "a b" / "R")]
    rc, err = _cli(argv, capsys)
    assert rc == 130
    assert err.strip().endswith("Start again with: femurbook " + shlex.join(argv))


# ----------------------------------------------------------------------------- the results folder
def _named_files(out):
    """Every file name summary.json and results.md give (file-like strings with a suffix of a run's files)."""
    text = (out / "summary.json").read_text() + (out / "results.md").read_text()
    return set(re.findall(r"[\w.-]+\.(?:png|gif|csv|md|npz|vtu|json)\b", text))


def _fake_3d(monkeypatch, stop_in_animation):
    """The 3D output without OpenGL: a picture written at once, an animation interrupted by Ctrl-C
    (``stop_in_animation``) or written."""
    from femurbook.results import report

    monkeypatch.setattr(report, "unavailable", lambda probe=None: None)
    monkeypatch.setattr(report, "render_result", lambda model, result, i, path, **kw: io.atomic_write(path, b"png"))

    def animation(model, result, path):
        if stop_in_animation:
            raise KeyboardInterrupt
        io.atomic_write(path, b"gif")

    monkeypatch.setattr(report, "animation", animation)


def test_a_results_folder_never_names_a_3d_file_it_does_not_hold(tmp_path, monkeypatch, capsys):
    # guards against: after Ctrl-C while drawing, summary.json and results.md listed femur_3d.png and adaptation.gif
    monkeypatch.setattr(pipeline_run, "build_femur", lambda edge=None, quick=False: ToyFemur())
    out = tmp_path / "R"
    _fake_3d(monkeypatch, stop_in_animation=True)
    rc, err = _cli(["run", "--max-iter", "2", "--no-progress", "--out", str(out)], capsys)
    assert rc == 130 and "interrupted while drawing the 3D picture and the animation" in err
    assert "Draw them with: femurbook run --resume --out" in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["render_3d"]["files"] == ["femur_3d.png"] and summary["render_3d"]["drawing"] == ["the animation"]
    assert "adaptation.gif" not in _named_files(out) and not (out / "adaptation.gif").exists()
    assert all((out / name).is_file() for name in _named_files(out)), _named_files(out)
    _fake_3d(monkeypatch, stop_in_animation=False)
    rc, err = _cli(shlex.split(err.split("Draw them with: ", 1)[1])[1:], capsys)  # the hint, followed
    assert rc == 0, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["render_3d"]["files"] == ["femur_3d.png", "adaptation.gif"] and "drawing" not in summary["render_3d"]
    assert {"femur_3d.png", "adaptation.gif", "convergence.png"} <= _named_files(out)
    assert all((out / name).is_file() for name in _named_files(out)), _named_files(out)


def test_sigkill_while_drawing_leaves_results_that_name_only_what_is_there(tmp_path, env):
    out = tmp_path / "R"
    args = ["run", "--quick", "--max-iter", "2", "--no-progress", "--out", out]
    p = start(["adaptation.gif", 1, *args], env, code=KILL_IN_WRITE)  # killed inside the animation's write
    p.wait(timeout=600)
    assert p.returncode == -signal.SIGKILL
    names = _named_files(out)
    assert "adaptation.gif" not in names and all((out / n).is_file() for n in names), names
    assert "still being drawn when this file was written: the animation" in (out / "results.md").read_text()
    run = femurbook([*args, "--resume"], env)
    assert run.returncode == 0, run.stderr
    assert json.loads((out / "summary.json").read_text())["render_3d"]["files"] == ["femur_3d.png", "adaptation.gif"]
    assert all((out / n).is_file() for n in _named_files(out))
