"""The same femur and the same answer whatever the CPU's code paths and the sparse solver.

Each CPU environment below switches a numerical library onto another code path of this
machine's CPU: OpenBLAS's Haswell kernels instead of the native ones, NumPy's SIMD
dispatch without the AVX-512 groups, MKL (PARDISO) restricted to AVX2. Each solver
environment runs another sparse Cholesky backend (``FEMURBOOK_SOLVER``): PARDISO, CHOLMOD,
feral and SuperLU, whose round-off differs far more than a code path's (another ordering,
another factorisation); the last one also takes NumPy and OpenBLAS off their native
kernels, as on a machine without MKL or AVX-512. In fresh processes we (1) load every
shipped model and regenerate the quick one with gmsh (CPU environments), (2) run
``femurbook run --quick`` to convergence, and assert that model hashes, converged sections
(every bar and shell), iterations and the summary (less wall times) are identical.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]

ENVIRONMENTS = {
    "plain": {},
    "openblas-haswell": {"OPENBLAS_CORETYPE": "Haswell"},
    "numpy-no-avx512": {"NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR"},
    "mkl-avx2": {"MKL_ENABLE_INSTRUCTIONS": "AVX2"},
}

#: the solver backends: each runs the quick femur (the model does not depend on the solver)
SOLVERS = {
    "solver-pardiso": {"FEMURBOOK_SOLVER": "pardiso"},
    "solver-cholmod": {"FEMURBOOK_SOLVER": "cholmod"},
    "solver-feral": {"FEMURBOOK_SOLVER": "feral"},
    "solver-superlu-no-avx512": {"FEMURBOOK_SOLVER": "superlu", "OPENBLAS_CORETYPE": "Haswell",
                                 "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR"},
}

#: beam trabeculae (their stimulus has a sign decided at a round-off zero in pure bending):
#: the quick femur with ``--trabeculae beams``, on the native path and the most different one
BEAMS = {
    "beams-plain": {},
    "beams-superlu-no-avx512": SOLVERS["solver-superlu-no-avx512"],
}

#: summary keys that are wall times (or carry them), or list the drawn files (the solver runs draw none)
TIMING_KEYS = ("wall_time_s", "build_time_s", "adaptation_time_s", "adaptation_time_this_session_s",
               "mean_solve_time_s", "time_split_s", "figures", "render_3d")

PROBE = """
import json
from femurbook.femur import model as femur
from femurbook.femur import shipped
out = {name: shipped.load_shipped(name).info["model_hash"] for name in shipped.SHIPPED_EDGES}
out["quick_regenerated"] = shipped.model_hash(femur.build_model(edge=femur.QUICK_EDGE, cache=False, regenerate=True))
print(json.dumps(out))
"""


def _env(extra, cache):
    env = {k: v for k, v in os.environ.items()
           if k not in ("OPENBLAS_CORETYPE", "NPY_DISABLE_CPU_FEATURES", "MKL_ENABLE_INSTRUCTIONS", "FEMURBOOK_SOLVER")}
    env.update(extra)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    env["FEMURBOOK_CACHE"] = str(cache)
    env["MPLBACKEND"] = "Agg"
    return env


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """For each environment: (model hashes, summary, converged arrays)."""
    base = tmp_path_factory.mktemp("machines")
    got = {}
    for name, extra in {**ENVIRONMENTS, **SOLVERS, **BEAMS}.items():
        env = _env(extra, base / "cache")
        hashes = None
        if name in ENVIRONMENTS:
            probe = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, timeout=600)
            assert probe.returncode == 0, probe.stderr[-2000:]
            hashes = json.loads(probe.stdout.strip().splitlines()[-1])
        out = base / name
        # the solver runs skip the figures: they are drawn from the same arrays compared here
        options = [] if name in ENVIRONMENTS else ["--no-figures"]
        if name in BEAMS:
            options += ["--trabeculae", "beams"]
        run = subprocess.run([sys.executable, "-m", "femurbook.cli", "run", "--quick", "--out", str(out),
                              "--no-progress", *options], env=env, capture_output=True, text=True, timeout=900)
        assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
        summary = json.loads((out / "summary.json").read_text())
        with np.load(out / "converged.npz") as z:
            arrays = {k: z[k] for k in z.files}
        got[name] = (hashes, summary, arrays)
    return got


def _without_timings(summary):
    s = {k: v for k, v in summary.items() if k not in TIMING_KEYS}
    s["model_info"] = {k: v for k, v in s.get("model_info", {}).items() if k != "times"}
    return s


@pytest.mark.slow
def test_models_are_identical_on_every_code_path(runs):
    hashes = {name: h for name, (h, _, _) in runs.items() if h is not None}
    first = hashes["plain"]
    for name, h in hashes.items():
        assert h == first, f"{name}: {h} != plain {first}"


@pytest.mark.slow
def test_the_generator_gives_the_shipped_femur(runs):
    """With the gmsh release the shipped models were made with, regenerating gives them back."""
    from femurbook.femur.meshing import load_gmsh
    gmsh = load_gmsh()

    from femurbook.femur import shipped

    made_with = shipped.manifest()["quick"]["generated_with"]["gmsh"]
    if gmsh.__version__ != made_with:
        pytest.skip(f"gmsh {gmsh.__version__} is installed; the shipped models were meshed with gmsh {made_with}")
    h = runs["plain"][0]
    assert h["quick_regenerated"] == h["quick"]


@pytest.mark.slow
def test_converged_sections_and_summary_are_identical(runs):
    _assert_identical(runs, "plain", [*ENVIRONMENTS, *SOLVERS])


@pytest.mark.slow
def test_beam_runs_are_identical_on_every_code_path_and_solver(runs):
    _assert_identical(runs, "beams-plain", list(BEAMS))
    assert runs["beams-plain"][1]["trabeculae"] == "beams"


def _assert_identical(runs, first, names):
    _, s0, a0 = runs[first]
    assert s0["converged"]
    state = [k for k in a0 if k.startswith(("bar_sections", "shell_sections"))]
    assert state, f"converged.npz of {first} holds no sections: {sorted(a0)}"
    for name in names:
        _, s, a = runs[name]
        assert s["iterations"] == s0["iterations"], f"{name}: {s['iterations']} iterations, {first} {s0['iterations']}"
        for k in state:
            assert np.array_equal(a[k], a0[k]), f"{name}: converged {k} differs from {first}"
        assert _without_timings(s) == _without_timings(s0), f"{name}: summary differs from {first}"


@pytest.mark.slow
@pytest.mark.parametrize("name", ["plain", "beams-plain"])
def test_tension_and_compression_are_far_from_a_roundoff_zero(runs, name):
    """The figures and the anatomy checks split effective bars by the sign of their strain.
    Round-off of a strain is of order 1e-16 times the largest one (< 0.1): every effective bar's
    strain must be many orders of magnitude above that, so no bar changes side between machines."""
    _, _, a = runs[name]
    effective = a["bar_sections"][-1] != -1
    e = np.abs(a["bar_strain"][effective])
    assert e.size and e.min() > 1e-9, f"{name}: an effective bar has |strain| {e.min():.1e}"
