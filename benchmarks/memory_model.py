"""Where a model's memory goes: the structure's cached arrays, K and its copies, PARDISO's factor.

Builds the model (``--edge``, default the paper scale; the 4× model is ``--edge 2.65``, from the
cache when a run has built it), its structure and stiffness, and prints the size of every array
the structure keeps for its pattern (element matrices, scatter matrices, DOF maps), of K and of the
copies the solve path makes (lower triangle, PARDISO's int32 indices and values), and PARDISO's
own memory report after the symbolic analysis (``iparm[14]`` peak of the analysis, ``[15]``
permanent, ``[16]`` the numeric factorisation's, kB; the factor's non-zeros ``iparm[17]``),
with the process's peak RSS at each step.  No numeric factorisation is run (``--factor`` runs one).

Run:  python benchmarks/memory_model.py [--edge 2.65] [--factor]
"""
from __future__ import annotations

import argparse
import resource
import sys
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp

sys.path.insert(0, str(Path(__file__).resolve().parent))
import mkl_direct as md  # noqa: E402


def rss_gb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 / 1e9


def nbytes(v) -> int:
    if isinstance(v, np.ndarray):
        return v.nbytes
    if sp.issparse(v):
        v = v.tocsr() if not hasattr(v, "indptr") else v
        return v.data.nbytes + v.indices.nbytes + v.indptr.nbytes
    if isinstance(v, dict):
        return sum(nbytes(x) for x in v.values())
    if isinstance(v, (list, tuple)):
        return sum(nbytes(x) for x in v)
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--edge", type=float, default=None)
    ap.add_argument("--factor", action="store_true", help="also run one numeric factorisation")
    a = ap.parse_args(argv)
    from femurbook.femur import build_model

    print(f"CPU: {md.cpu()}; {md.mkl_version()}")
    t = time.perf_counter()
    model = build_model(edge=a.edge)
    print(f"model edge {a.edge or 'default'}: {len(model.nodes):,} nodes, {len(model.bars):,} bars, "
          f"{len(model.shells):,} shells, {len(model.tets):,} tets; loaded in {time.perf_counter() - t:.1f} s "
          f"(cached: {model.info.get('cached')}); peak RSS {rss_gb():.2f} GB")
    print(f"  model arrays: {sum(nbytes(getattr(model, k)) for k in ('nodes', 'bars', 'shells', 'tets')) / 1e6:.0f} MB")
    s = model.structure()
    t = time.perf_counter()
    K = s.stiffness()
    print(f"structure + pattern + first stiffness: {time.perf_counter() - t:.1f} s; peak RSS {rss_gb():.2f} GB")
    asm = s._assembly_data() if hasattr(s, "_assembly_data") else s._pattern_data()
    pat = dict(vars(asm)) if not isinstance(asm, dict) else asm
    for i, st in enumerate(pat.pop("sets", None) or []):  # element sets: their cached unit matrices
        for k, v in getattr(st, "__dict__", {}).items():
            pat[f"set {i} {getattr(st, 'kind', '')}.{k}"] = v
    if isinstance(pat.get("scatter"), list):
        pat["scatter"] = {f"{i}.{j}": S for i, terms in enumerate(pat["scatter"])
                          for j, S in enumerate(terms if isinstance(terms, (list, tuple)) else [terms])}
    rows = sorted(((nbytes(v), k) for k, v in pat.items()), reverse=True)
    total = sum(b for b, _ in rows)
    print(f"the structure's pattern cache: {total / 1e6:.0f} MB in all; the largest entries:")
    for b, k in rows[:12]:
        v = pat[k]
        kind = (f"{v.dtype} {v.shape}" if isinstance(v, np.ndarray) else
                "dict of sparse " + ", ".join(f"{kk} {vv.nnz:,} nnz" for kk, vv in v.items()) if isinstance(v, dict) else type(v).__name__)
        print(f"  {k:<20}{b / 1e6:9.0f} MB  {kind}")
    kb = nbytes(K)
    print(f"K (free DOFs, full symmetric CSR): {K.shape[0]:,} DOF, {K.nnz:,} non-zeros, {kb / 1e6:.0f} MB "
          f"(data {K.data.dtype}, indices {K.indices.dtype})")
    low = (K.nnz + K.shape[0]) // 2
    print(f"  solve-path arrays per the package's code (the solver's pattern shares K's read-only index arrays): "
          f"lower-triangle positions int32 {low * 4 / 1e6:.0f} MB, PARDISO int32 ja + values {low * 12 / 1e6:.0f} MB "
          "(each factorisation gathers K's lower values straight into them)")
    P = md.Pardiso(K)
    del K
    t = time.perf_counter()
    P.analyse()
    st = P.stats()
    print(f"PARDISO analysis {time.perf_counter() - t:.1f} s: factor {st['factor_nnz']:,} non-zeros "
          f"= {st['factor_nnz'] * 8 / 1e9:.2f} GB of values; {st['mflop'] / 1e3:.1f} GFlop per factorisation")
    print(f"  MKL's memory report: analysis peak {st['peak_analysis_kb'] / 1e6:.2f} GB, permanent "
          f"{st['permanent_kb'] / 1e6:.2f} GB, numeric factorisation {st['factor_kb'] / 1e6:.2f} GB; "
          f"solver peak = max(peak, permanent + numeric) = "
          f"{max(st['peak_analysis_kb'], st['permanent_kb'] + st['factor_kb']) / 1e6:.2f} GB")
    print(f"  peak RSS after analysis {rss_gb():.2f} GB")
    if a.factor:
        t = time.perf_counter()
        P.factor()
        print(f"numeric factorisation {time.perf_counter() - t:.1f} s; peak RSS {rss_gb():.2f} GB")
    P.release()
    print(md.machine_note())
    return 0


if __name__ == "__main__":
    sys.exit(main())
