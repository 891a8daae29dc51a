"""The record of a run: the history columns, the geometry the volumes need, the
:class:`AdaptationResult` of :func:`femurbook.method.adaptation.adapt` and its CSV.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import CheckpointError, FemurbookError
from ..fe.elements import KINDS
from ..fe.geometry import bar_vectors
from ..io import atomic_write
from .mechanostat import PAPER, AdaptationParameters, bar_area, convergence, effective_bars, effective_sections

#: Columns of the history, one row per solved state (units in the names; strains plain).
HISTORY_COLUMNS = (
    "iteration", "effective_bars", "effective_fraction", "trabecular_volume_mm3", "cortical_volume_mm3",
    "bars_unchanged", "shells_unchanged", "effective_change", "converged",
    "bar_strain_p05", "bar_strain_p50", "bar_strain_p95", "bar_strain_max",
    "shell_strain_p05", "shell_strain_p50", "shell_strain_p95", "shell_strain_max",
    "bars_in_lazy_zone", "compliance_Nmm", "max_displacement_mm", "residual", "residual_bound", "solve_time_s", "wall_time_s",
    "assembly_time_s", "factor_time_s", "substitution_time_s", "recovery_time_s", "update_time_s",
    "checkpoint_time_s", "pattern_time_s", "analysis_time_s", "numeric_factor_time_s",
)
#: wall-clock columns (s): they differ from run to run, everything else is deterministic.
#: ``solve_time_s`` is the whole ``Structure.solve`` (assembly + factor + substitution +
#: recovery); ``update_time_s`` the mechanostat rule, the convergence test and this record;
#: ``checkpoint_time_s`` writing the checkpoint; ``wall_time_s`` is cumulative. Inside
#: those: ``pattern_time_s`` the DOF map and K's pattern (part of ``assembly_time_s``, first
#: iteration only), ``analysis_time_s`` the solver's symbolic analysis (part of
#: ``factor_time_s``, first iteration only) and ``numeric_factor_time_s`` the numeric
#: factorisation with its value gather and pivot read (the rest of ``factor_time_s``).
TIMING_COLUMNS = ("solve_time_s", "wall_time_s", "assembly_time_s", "factor_time_s", "substitution_time_s",
                  "recovery_time_s", "update_time_s", "checkpoint_time_s", "pattern_time_s", "analysis_time_s",
                  "numeric_factor_time_s")



# ------------------------------------------------------------------ geometry
def trabeculae(structure) -> str:
    """The structure's trabecular element kind, "bars" or "beams" (a structure with beams and no bars).

    ``adapt`` re-sizes that kind by the paper's rule; its "bars" in the history and the
    result are then the beams (radius, sections, effective count), with the beams'
    largest surface strain (axial plus bending) as the stimulus.
    """
    nb, nbeam = len(structure.bars), len(getattr(structure, "beams", ()))
    if nb and nbeam:
        raise FemurbookError("adapt re-sizes one trabecular element kind: this structure has both bars and beams")
    return "beams" if nbeam else "bars"


def _set_radius(structure, kind: str, radius) -> None:
    """Size the trabecular ``kind`` by its radii (mm): its size is the area π r² (bars) or the radius (beams)."""
    structure.set_size(kind, bar_area(radius) if KINDS[kind].values[0] == "area" else radius)


def _stimulus(result, kind: str) -> np.ndarray:
    """The stimulus strain of ``kind``'s elements: a bar's axial strain, a beam's largest surface
    strain |ε_axial| + r·|κ| (signed as the axial strain)."""
    return result.blocks[kind]["strain"]


def trabecular_lengths(structure) -> np.ndarray:
    """Length (mm) of every trabecular element (bar, or beam if the structure has beams)."""
    return bar_vectors(structure.nodes, structure.blocks[trabeculae(structure)].conn)[1]


def shell_areas(structure) -> np.ndarray:
    """Area (mm²) of every shell triangle of the structure."""
    return structure.shell_area


def trabecular_volume(radius, lengths, params: AdaptationParameters = PAPER) -> float:
    """Σ A·L over the effective bars (mm³): removed bars do not count."""
    eff = effective_bars(radius, params)
    return float(np.sum(bar_area(np.asarray(radius)[eff]) * np.asarray(lengths)[eff]))


def cortical_volume(thickness, areas) -> float:
    """Σ t·area over the shells (mm³)."""
    return float(np.sum(np.asarray(thickness) * np.asarray(areas)))


# ------------------------------------------------------------------ result
@dataclass
class AdaptationResult:
    """Everything a run produces.

    ``bar_sections`` / ``shell_sections`` hold every state 0..iterations as section
    indices ((n_states, m) and (n_states, k), int16; -1 = near-zero), so any
    iteration can be redrawn (:meth:`bar_radius_at`). ``bar_strain`` and
    ``shell_strain`` are the strains of the last (converged) state.
    """

    params: AdaptationParameters
    history: dict
    bar_sections: np.ndarray
    shell_sections: np.ndarray
    bar_strain: np.ndarray
    shell_strain: np.ndarray
    converged: bool
    bar_length: np.ndarray = field(repr=False, default=None)
    shell_area: np.ndarray = field(repr=False, default=None)

    @property
    def iterations(self) -> int:
        """Number of updates done (the paper's 'iterations to convergence')."""
        return len(self.bar_sections) - 1

    @property
    def total_bars(self) -> int:
        return self.bar_sections.shape[1]

    def bar_radius_at(self, i: int) -> np.ndarray:
        """Bar radii (mm) of state i (0 = base model, -1 = last)."""
        return self.params.bar_radius.size_of(self.bar_sections[i])

    def shell_thickness_at(self, i: int) -> np.ndarray:
        """Shell thicknesses (mm) of state i."""
        return self.params.shell_thickness.size_of(self.shell_sections[i])

    @property
    def bar_radius(self) -> np.ndarray:
        return self.bar_radius_at(-1)

    @property
    def shell_thickness(self) -> np.ndarray:
        return self.shell_thickness_at(-1)

    @property
    def effective(self) -> np.ndarray:
        """Mask of effective (not near-zero) bars in the last state."""
        return effective_sections(self.bar_sections[-1])

    @property
    def effective_bars(self) -> int:
        return int(np.count_nonzero(self.effective))

    @property
    def wall_time_s(self) -> float:
        return float(self.history["wall_time_s"][-1])

    def row(self, i: int) -> dict:
        """History row of state i as a dict."""
        return {k: (v[i].item() if hasattr(v[i], "item") else v[i]) for k, v in self.history.items()}

    def message(self) -> str:
        last = self.row(-1)
        if self.converged:
            return (f"converged after {self.iterations} iterations: {last['effective_bars']:,} effective bars "
                    f"of {self.total_bars:,}")
        return (f"NOT converged: stopped at the maximum of {self.params.max_iterations} iterations "
                f"({last['bars_unchanged']:.2%} of bars and {last['shells_unchanged']:.2%} of shells unchanged, "
                f"effective bar count changing by {last['effective_change']:.3%})")

    def save(self, path, **extra) -> Path:
        """Write the result (and any ``extra`` arrays, e.g. the geometry) to a compressed ``.npz``, atomically."""
        path = Path(path)
        arrays = _result_arrays(self)
        arrays.update({k: np.asarray(v) for k, v in extra.items()})
        _atomic_savez(path, arrays, compressed=True)
        return path

    @classmethod
    def load(cls, path) -> "AdaptationResult":
        data = _read_npz(path)
        try:
            return _result_from_arrays(data)
        except KeyError as exc:
            raise CheckpointError(f"{path} is not a femurbook adaptation result (missing {exc})") from None


def _result_arrays(res: AdaptationResult) -> dict:
    arrays = {f"history_{k}": np.asarray(v) for k, v in res.history.items()}
    arrays.update(
        params=np.array(json.dumps(res.params.to_dict())),
        bar_sections=res.bar_sections, shell_sections=res.shell_sections,
        bar_strain=res.bar_strain, shell_strain=res.shell_strain,
        converged=np.array(res.converged),
        bar_length=res.bar_length if res.bar_length is not None else np.zeros(0),
        shell_area=res.shell_area if res.shell_area is not None else np.zeros(0),
    )
    return arrays


def _result_from_arrays(data: dict) -> AdaptationResult:
    history = {k[len("history_"):]: data[k] for k in data if k.startswith("history_")}
    history = {k: history[k] for k in HISTORY_COLUMNS if k in history}
    return AdaptationResult(
        params=AdaptationParameters.from_dict(json.loads(str(data["params"]))),
        history=history,
        bar_sections=data["bar_sections"], shell_sections=data["shell_sections"],
        bar_strain=data["bar_strain"], shell_strain=data["shell_strain"],
        converged=bool(data["converged"]), bar_length=data["bar_length"], shell_area=data["shell_area"],
    )



# ------------------------------------------------------------------ files
def _atomic_savez(path: Path, arrays: dict, compressed: bool = False) -> None:
    atomic_write(path, arrays, compressed=compressed)


def _read_npz(path) -> dict:
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise CheckpointError(f"no checkpoint at {path}") from None
    except Exception as exc:  # zip / format errors: a truncated or foreign file
        raise CheckpointError(f"checkpoint {path} is corrupted or not a femurbook checkpoint ({exc})") from None


# ------------------------------------------------------------------ one row per state
def _percentiles(x: np.ndarray) -> list[float]:
    if x.size == 0:
        return [np.nan] * 4
    p = np.percentile(x, [5, 50, 95])
    return [float(p[0]), float(p[1]), float(p[2]), float(x.max())]


def _record(i, r, radius, thickness, test, lengths, areas, params, kind="bars") -> dict:
    """The history row of state ``i`` from its solve ``r`` and sizes (mm): effective bars, volumes,
    strain percentiles, the lazy zone's share and ``test``, the state's :class:`Convergence` against
    the one before (None for state 0). The solve strategy adds its :func:`response`, the observers
    the timings."""
    eff = effective_bars(radius, params)
    row = dict(iteration=i, effective_bars=int(eff.sum()),
               effective_fraction=float(eff.mean()) if eff.size else np.nan,
               trabecular_volume_mm3=trabecular_volume(radius, lengths, params),
               cortical_volume_mm3=cortical_volume(thickness, areas))
    if test is None:
        row.update(bars_unchanged=np.nan, shells_unchanged=np.nan, effective_change=np.nan, converged=False)
    else:
        row.update(bars_unchanged=test.bars_unchanged, shells_unchanged=test.shells_unchanged,
                   effective_change=test.effective_change, converged=test.converged)
    eb = np.abs(_stimulus(r, kind)[eff]) if radius.size else np.zeros(0)
    es = np.abs(r.shell_strain) if thickness.size else np.zeros(0)
    for name, vals in (("bar", eb), ("shell", es)):
        for q, v in zip(("p05", "p50", "p95", "max"), _percentiles(vals)):
            row[f"{name}_strain_{q}"] = v
    row["bars_in_lazy_zone"] = float(params.mechanostat.in_lazy_zone(eb).mean()) if eb.size else np.nan
    return row


def response(loads, results) -> dict:
    """The history entries of a state's solve over its load cases (``loads[c]`` (n, 6) N and N·mm,
    ``results[c]``): the compliance Σ f·u summed over the cases (N·mm), the largest displacement
    (mm), and the residual and its bound of the case nearest its bound."""
    compliance = 0.0
    for f, x in zip(loads, results):
        u = np.zeros((len(f), 6))
        u[:, : x.displacement.shape[1]] = x.displacement
        u[:, 3:] = x.rotation
        f = np.asarray(f, float)
        compliance += float(np.sum(f * u[:, : f.shape[1]]))  # (n, d) forces only, or (n, 6) with moments
    worst = results[0] if len(results) == 1 else max(results, key=lambda x: x.residual / x.residual_bound)
    return {"compliance_Nmm": compliance,
            "max_displacement_mm": max(float(np.linalg.norm(x.displacement, axis=1).max()) for x in results),
            "residual": float(worst.residual), "residual_bound": float(worst.residual_bound)}


def history_arrays(rows) -> dict:
    """The history as one array per column of :data:`HISTORY_COLUMNS` (NaN where a row lacks it)."""
    return {c: np.array([row.get(c, np.nan) for row in rows]) for c in HISTORY_COLUMNS}


def _make_result(params, rows, states_b, states_s, last_strain, converged, lengths, areas) -> AdaptationResult:
    history = history_arrays(rows)
    m, k = len(lengths), len(areas)
    return AdaptationResult(
        params=params, history=history,
        bar_sections=np.array(states_b, dtype=np.int16).reshape(len(states_b), m),
        shell_sections=np.array(states_s, dtype=np.int16).reshape(len(states_s), k),
        bar_strain=last_strain[0], shell_strain=last_strain[1], converged=converged,
        bar_length=lengths, shell_area=areas,
    )


def history_csv(result: AdaptationResult, path) -> Path:
    """Write the history as CSV (one row per state; strains plain, volumes mm³, times s)."""
    path = Path(path)
    cols = list(result.history)
    lines = [",".join(cols)]
    for i in range(len(result.history["iteration"])):
        vals = []
        for c in cols:
            v = result.history[c][i]
            vals.append(str(int(v)) if isinstance(v, (np.integer, np.bool_, bool)) else repr(float(v)))
        lines.append(",".join(vals))
    atomic_write(path, "\n".join(lines) + "\n")
    return path
