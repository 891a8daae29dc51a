"""The cost of each extra load case: one factorisation, several right-hand sides.

On the default model (base sizes), ``Structure.solve_cases`` with 1, 2, 4 and 8 load cases (the
model's own load turned about the long (z) axis in steps of 45°, so that the cases differ): one
assembly, one numeric factorisation, then per case a substitution (with refinement) and a strain
recovery.  Its ``Result.timings`` give the split; min over ``--repeats`` after a warm-up solve
(pattern and symbolic analysis done).  Printed: each part, and the substitution and recovery per
case, and the cost of one extra case as a fraction of the factorisation.

Then the same K with PARDISO called directly (``benchmarks/mkl_direct.py``): c right-hand sides
as c phase-33 calls (what the package did before ``Factor.solve_many``) against one phase-33 call
with nrhs = c (one pass over the factor for all of them).  Timings printed, never asserted.

Run:  python benchmarks/multi_rhs.py [--repeats 3] [--quick]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import mkl_direct as md  # noqa: E402

CASES = (1, 2, 4, 8)


def turned_loads(s, c: int) -> np.ndarray:
    """(c, n, 6): the structure's load turned about z by 0°, 45°, … (forces and moments)."""
    L = s.loads  # (n, 6) forces and moments of the model, N and N·mm
    out = np.zeros((c, *L.shape))
    for j in range(c):
        a = np.pi / 4 * j
        R = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
        out[j, :, :3] = L[:, :3] @ R.T
        out[j, :, 3:] = L[:, 3:] @ R.T
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args(argv)
    from femurbook.femur import build_model

    print(f"CPU: {md.cpu()}; {md.mkl_version()}; {md.threads()} MKL threads")
    print(md.machine_note())
    model = build_model(edge=9.0 if a.quick else None)
    s = model.structure()
    s.solve()  # warm-up: pattern, symbolic analysis
    print(f"model: {len(model.nodes):,} nodes, {len(model.bars):,} bars, {len(model.shells):,} shells, base sizes")
    print(f"\n-- Structure.solve_cases (min of {a.repeats}) --")
    print(f"{'cases':>6}{'assembly s':>12}{'factor s':>10}{'subst s':>9}{'recov s':>9}{'subst/case':>12}"
          f"{'recov/case':>12}{'(subst+recov)/case':>20}{'/ factor':>10}")
    for c in CASES:
        L = turned_loads(s, c)
        best = None
        for _ in range(a.repeats):
            r = s.solve_cases(L)[0].timings
            best = r if best is None else {k: min(best[k], r[k]) for k in r}
        per = (best["substitution"] + best["recovery"]) / c
        print(f"{c:6d}{best['assembly']:12.3f}{best['factor']:10.3f}{best['substitution']:9.3f}{best['recovery']:9.3f}"
              f"{best['substitution'] / c:12.3f}{best['recovery'] / c:12.3f}{per:20.3f}{100 * per / best['factor']:9.1f}%")

    print(f"\n-- PARDISO phase 33 on the same K: c calls with one right-hand side vs one call with c (min of {a.repeats}) --")
    K = s.stiffness()
    P = md.Pardiso(K)
    P.analyse()
    t_f = min(P.factor() for _ in range(2))
    idx = s.free_dof_index()
    has = idx >= 0
    print(f"numeric factorisation {t_f:.3f} s; factor {P.stats()['factor_nnz']:,} non-zeros")
    print(f"{'c':>3}{'c single calls s':>18}{'one call nrhs=c s':>19}{'per case, single':>18}{'per case, block':>17}"
          f"{'max |Δx| rel':>14}")
    for c in CASES:
        L = turned_loads(s, c)
        B = np.zeros((K.shape[0], c))
        for j in range(c):
            B[idx[has], j] = L[j][has]
        t1 = t2 = np.inf
        for _ in range(a.repeats):
            t = time.perf_counter()
            X1 = np.column_stack([P.solve(B[:, j]) for j in range(c)])
            t1 = min(t1, time.perf_counter() - t)
            t = time.perf_counter()
            X2 = P.solve(B)
            t2 = min(t2, time.perf_counter() - t)
        d = float(np.max(np.abs(X1 - X2)) / np.max(np.abs(X1)))
        print(f"{c:3d}{t1:18.3f}{t2:19.3f}{t1 / c:18.3f}{t2 / c:17.3f}{d:14.1e}")
    P.release()
    print(md.machine_note())
    return 0


if __name__ == "__main__":
    sys.exit(main())
