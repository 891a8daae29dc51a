"""The study's table: one row per run read from the run folders, written as ``table.csv`` and
``table.parquet``, the sensitivity ranking (standardised regression coefficients; Sobol
indices from SALib for a ``sobol`` design), the plots of each output against each factor,
and the provenance of the runs (commit, CPU, versions, date). Every file atomically.
"""
from __future__ import annotations

import csv
import io
import json
import os
import platform
import subprocess
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from ...io import atomic_write
from ..output import write_json
from .catalogue import CATEGORICAL_FACTORS, StudyError, axis_label, output_value
from .spec import Study, sobol_problem


def run_state(folder) -> dict:
    """The state a run folder records in ``status.json`` ({"state": "missing"} when it has none)."""
    try:
        return json.loads((Path(folder) / "status.json").read_text())
    except (OSError, ValueError):
        return {"state": "missing"}


def collect(study: Study, out) -> list[dict]:
    """One row per run, read from the run folders: id, state, factor values, outputs, error, time."""
    out = Path(out)
    rows = []
    for run in study.runs:
        folder = out / run.id
        st = run_state(folder)
        row = {"run": run.id, "state": st.get("state", "missing")}
        for k in study.factors:
            row[k] = run.values[k]
        summary = {}
        if row["state"] == "done":
            try:
                summary = json.loads((folder / "summary.json").read_text())
            except (OSError, ValueError):
                row["state"] = "failed"
                st["error"] = "summary.json unreadable"
        for o in study.outputs:
            row[o] = output_value(summary, o) if summary else float("nan")
        row["error"] = st.get("error") or ""
        row["run_time_s"] = float(summary.get("wall_time_s", float("nan"))) if summary else float("nan")
        rows.append(row)
    return rows


def write_table(rows: list[dict], out) -> None:
    """``table.csv`` and ``table.parquet`` in ``out`` (written atomically)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    out = Path(out)
    _write_csv(out / "table.csv", [{k: (repr(v) if isinstance(v, float) else v) for k, v in r.items()}
                                   for r in rows], list(rows[0]))
    table = pa.Table.from_pylist(rows)
    atomic_write(out / "table.parquet", lambda tmp: pq.write_table(table, tmp))


def read_table(path) -> list[dict]:
    """Rows of a study's ``table.csv`` (numbers as floats, text as text)."""
    def conv(v):
        try:
            return float(v)
        except ValueError:
            return v

    with open(path, newline="") as fh:
        return [{k: conv(v) for k, v in r.items()} for r in csv.DictReader(fh)]


def numeric_factors(study: Study) -> list[str]:
    return [k for k in study.factors if k not in CATEGORICAL_FACTORS]


def standardised_regression(rows: list[dict], factors: list[str], outputs: list[str]) -> list[dict]:
    """Standardised regression coefficients of each output on the factors (finished runs only).

    For output y and factors x_j: fit z(y) = sum_j SRC_j z(x_j) by least squares on the
    standardised values (z = (v - mean)/SD). |SRC_j| ranks the factors; R² says how much
    of the variation a linear model explains (SRC is trustworthy when R² is near 1).
    Returns rows {output, factor, src, rank, r2, n}; none for an output with fewer runs than factors + 2.
    """
    ok = [r for r in rows if r.get("state") == "done"]
    fac = [f for f in factors if len({r[f] for r in ok}) > 1]
    res = []
    if not fac:
        return res
    X = np.array([[float(r[f]) for f in fac] for r in ok])
    for o in outputs:
        y = np.array([float(r[o]) for r in ok])
        good = np.isfinite(y)
        Xg, yg = X[good], y[good]
        if len(yg) < len(fac) + 2 or np.std(yg) == 0 or np.any(np.std(Xg, axis=0) == 0):
            continue
        zx = (Xg - Xg.mean(0)) / Xg.std(0)
        zy = (yg - yg.mean()) / yg.std()
        beta, *_ = np.linalg.lstsq(zx, zy, rcond=None)
        r2 = 1.0 - float(np.sum((zy - zx @ beta) ** 2) / np.sum(zy**2))
        order = np.argsort(-np.abs(beta), kind="stable")
        rank = np.empty(len(fac), int)
        rank[order] = np.arange(1, len(fac) + 1)
        res += [{"output": o, "factor": f, "src": float(b), "rank": int(k), "r2": r2, "n": int(len(yg))}
                for f, b, k in zip(fac, beta, rank)]
    return res


def sobol_indices(study: Study, rows: list[dict]) -> list[dict]:
    """First-order and total Sobol indices (SALib) of each output of a sobol design; needs every run done."""
    try:
        from SALib.analyze import sobol
    except ImportError:
        raise StudyError("Sobol indices need SALib: pip install SALib (the 'sobol' extra)") from None

    problem = sobol_problem(study)
    res = []
    for o in study.outputs:
        y = np.array([float(r[o]) if r.get("state") == "done" else np.nan for r in rows])
        if not np.all(np.isfinite(y)):
            continue
        s = sobol.analyze(problem, y, calc_second_order=False, seed=study.seed)
        res += [{"output": o, "factor": f, "S1": float(a), "S1_conf": float(b), "ST": float(c), "ST_conf": float(d)}
                for f, a, b, c, d in zip(problem["names"], s["S1"], s["S1_conf"], s["ST"], s["ST_conf"])]
    return res


def _write_csv(path: Path, rows: list[dict], cols=None) -> None:
    """``rows`` as CSV at ``path`` (``cols``: the header; default the first row's keys), atomically."""
    text = io.StringIO(newline="")
    w = csv.DictWriter(text, fieldnames=cols or (list(rows[0]) if rows else ["output", "factor"]))
    w.writeheader()
    w.writerows(rows)
    atomic_write(path, text.getvalue())


def write_outputs(study: Study, out, rows, scheduler=None, worker_cpus=None) -> None:
    """The table, the sensitivity ranking, the plots and the provenance of the study in ``out``."""
    out = Path(out)
    write_table(rows, out)
    src = standardised_regression(rows, numeric_factors(study), study.outputs)
    _write_csv(out / "sensitivity.csv", src, ["output", "factor", "src", "rank", "r2", "n"])
    if study.design == "sobol":
        _write_csv(out / "sensitivity_sobol.csv", sobol_indices(study, rows))
    from ...results import plots

    import matplotlib.pyplot as plt

    columns = list(numeric_factors(study)) + list(study.outputs)
    fig = plots.study_scatter(rows, numeric_factors(study), study.outputs, {c: axis_label(c) for c in columns})
    if fig is not None:
        atomic_write(out / "outputs_vs_factors.png", fig, dpi=100)
        plt.close(fig)
    fig = plots.sensitivity_ranking(src)
    if fig is not None:
        atomic_write(out / "sensitivity.png", fig, dpi=100)
        plt.close(fig)
    if worker_cpus is not None or not (out / "provenance.json").is_file():  # runs were made in this session
        write_json(out / "provenance.json", provenance(scheduler, worker_cpus))


def provenance(scheduler=None, worker_cpus=None) -> dict:
    """Where and when a study ran: femurbook commit, machine CPU, versions, date (UTC).

    ``worker_cpus``: the CPU models of the workers (on a cluster they may differ from this machine's).
    """
    try:
        import dask
        dask_version = dask.__version__
    except ImportError:
        dask_version = None
    root = Path(__file__).resolve().parents[3]
    try:
        commit = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                                timeout=10).stdout.strip() or None
        dirty = bool(subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--", "femurbook"],
                                    capture_output=True, text=True, timeout=10).stdout.strip())
    except (OSError, subprocess.SubprocessError):
        commit, dirty = None, None
    from ... import __version__

    return {"date": _now(), "femurbook": __version__, "commit": commit, "package_modified": dirty,
            "cpu": cpu_model(), "worker_cpus": worker_cpus, "cores": os.cpu_count(), "machine": platform.machine(), "system": platform.system(),
            "python": platform.python_version(), "numpy": np.__version__, "dask": dask_version,
            "scheduler": scheduler or ("LocalCluster" if dask_version else "LocalPool"), "solver": os.environ.get("FEMURBOOK_SOLVER", "default")}


def cpu_model() -> str:
    """The CPU's model name (from /proc/cpuinfo on Linux)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


