"""The paper's loop and nothing else (Section 2.2): solve, record, test, update.

    state 0 = initial sections
    while a state is not yet solved (state i):
        set the sizes of state i, solve                 -> one stimulus strain per bar and shell
        test state i against state i-1 (from i = 1)     -> converged?
        record state i                                  -> its history row
        if not converged and i < max_iterations: state i+1 = the mechanostat rule on state i

Read :func:`step` beside the loops of chapters 5 (5.6) and 6 (the loop written out): the same
steps in the same order. What a run adds is passed in. ``solve`` is the strategy for one state
(:func:`solve_loads`, the structure's own loads, or :func:`solve_cases`, several load cases
combined into one stimulus); ``observers`` watch every finished step (timings, progress,
checkpoints, :mod:`femurbook.method.observers`). :func:`femurbook.method.adaptation.adapt`
composes them.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import FemurbookError
from .mechanostat import AdaptationParameters, convergence, update_bar_radius, update_shell_thickness
from ..fe.elements import KINDS
from .record import _record, _set_radius, _stimulus, response, shell_areas, trabecular_lengths, trabeculae
from .stimulus import combine_strains


@dataclass
class State:
    """Where a run stands: the sections of states 0..n (int16, -1 = removed), the history rows of
    the states solved so far, the last solved state's stimulus (bars, shells) and whether it passed
    the convergence test. At most one state is computed and not yet solved."""

    bar_sections: list
    shell_sections: list
    rows: list = field(default_factory=list)
    strain: tuple = field(default_factory=lambda: (np.zeros(0), np.zeros(0)))
    converged: bool = False

    @property
    def solved(self) -> int:
        """Number of states solved (the next to solve is state ``solved``)."""
        return len(self.rows)

    @property
    def done(self) -> bool:
        """Every computed state is solved: converged, or at ``max_iterations``."""
        return len(self.rows) >= len(self.bar_sections)

    def sizes(self, i: int, params: AdaptationParameters) -> tuple[np.ndarray, np.ndarray]:
        """Bar radii and shell thicknesses (mm) of state ``i``."""
        b, s = self.bar_sections[i], self.shell_sections[i]
        return (params.bar_radius.size_of(b) if b.size else np.zeros(0),
                params.shell_thickness.size_of(s) if s.size else np.zeros(0))


def next_sections(state: State, params: AdaptationParameters) -> None:
    """Append state i+1: the mechanostat rule (Equation 1, removal, regeneration, snap) on the
    last state's sizes and the last solved state's stimulus."""
    bars, shells = state.bar_sections[-1], state.shell_sections[-1]
    e_bars, e_shells = state.strain
    state.bar_sections.append(params.bar_radius.section_index(
        update_bar_radius(params.bar_radius.size_of(bars), e_bars, params)) if bars.size else bars.copy())
    state.shell_sections.append(params.shell_thickness.section_index(
        update_shell_thickness(params.shell_thickness.size_of(shells), e_shells, params))
        if shells.size else shells.copy())


# ------------------------------------------------------------------ how a state is solved
def solve_loads(structure):
    """The structure under its own loads: (result, its compliance, largest displacement, residual)."""
    r = structure.solve()
    return r, response([structure.loads], [r])


def solve_cases(cases, stimulus: str = "max", cycles=None):
    """A solve strategy for several load cases (c, n, 6), one factorisation: each element's
    stimulus is :func:`femurbook.method.stimulus.combine_strains` of its strains; the result
    carries the first case's displacements, the response sums compliance over the cases."""
    cases = np.asarray(cases, float)
    combine_strains(np.zeros((len(cases), 1)), stimulus, cycles)  # a bad stimulus or cycles fails here

    def solve(structure):
        rs = structure.solve_cases(cases)
        r = rs[0].with_strains({kind: combine_strains([x.blocks[kind]["strain"] for x in rs], stimulus, cycles)
                                for kind, cls in KINDS.items() if cls.adapted})
        return r, response(cases, rs)

    return solve


# ------------------------------------------------------------------ the loop
def step(structure, params: AdaptationParameters, state: State, solve=solve_loads) -> dict:
    """Solve, test, record and update the first state not yet solved; returns its history row."""
    kind, i = trabeculae(structure), state.solved
    radius, thickness = state.sizes(i, params)
    if radius.size:
        _set_radius(structure, kind, radius)                        # bars: area π r²; beams: radius
    if thickness.size:
        structure.set_shell_thickness(thickness)
    result, row_response = solve(structure)                         # K u = f -> strains
    strain = (np.asarray(_stimulus(result, kind), float).copy() if radius.size else np.zeros(0),
              np.asarray(result.shell_strain, float).copy() if thickness.size else np.zeros(0))
    if not (np.all(np.isfinite(strain[0])) and np.all(np.isfinite(strain[1]))):
        raise FemurbookError(f"the solve of iteration {i} gave non-finite strains")
    test = None
    if i:                                                           # the paper's test, state i-1 -> i
        radius_before, thickness_before = state.sizes(i - 1, params)
        test = convergence(radius_before, radius, thickness_before, thickness, params)
    row = _record(i, result, radius, thickness, test, trabecular_lengths(structure), shell_areas(structure), params, kind)
    row.update(row_response)
    state.rows.append(row)
    state.strain, state.converged = strain, bool(row["converged"])
    if not state.converged and i < params.max_iterations:
        next_sections(state, params)                                # state i+1
    return row


def iterate(structure, params: AdaptationParameters, state: State, solve=solve_loads, observers=()) -> State:
    """Run :func:`step` until every computed state is solved; after each step every observer is
    called with (state, row). The structure is left sized as the last state solved."""
    while not state.done:
        row = step(structure, params, state, solve)
        for observe in observers:
            observe(state, row)
    return state
