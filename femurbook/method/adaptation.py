"""The iterative process of the paper's Section 2.2: solve, resize, repeat until converged.

``adapt(structure, params)`` runs it on any :class:`femurbook.Structure` -- a plane
bar structure (the crane of chapter 3) or the femur's bars and shells::

    state 0 = initial sizes
    for i = 0, 1, 2, ...
        solve state i                                   -> strains of state i
        record state i (effective bars, volumes, strains, change from state i-1)
        if i > 0 and state i passes the convergence test against state i-1: stop
        if i == max_iterations: stop, not converged
        state i+1 = mechanostat update of state i
        checkpoint

So "converged after n iterations" means n updates, and the last state is solved
once, which gives the strains of the converged structure (Figure 6). Sizes are
always snapped to sections, so a state is stored exactly as section indices (int16).

The loop itself is :func:`femurbook.method.loop.iterate`; ``adapt`` composes it with a solve
strategy (one load case, or several) and the observers of :mod:`femurbook.method.observers`
(timings, progress, checkpoints), and resumes a checkpointed run.

A checkpoint (an ``.npz`` index written atomically by :func:`femurbook.io.atomic_write`
after every finished iteration, and a states file to which each iteration appends its new
states, :mod:`femurbook.method.checkpoint`) lets a run resume; the resumed run ends with results
identical to an uninterrupted one (timings apart). A run killed outright (SIGKILL,
power cut) keeps everything up to its last checkpoint; only the time that last
checkpoint took to write is not recorded (NaN in ``checkpoint_time_s``).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import CheckpointError, FemurbookError, ParameterError
from ..fe.checks import positive_finite
from ..fe.elements import KINDS
from .checkpoint import CHECKPOINT_FORMAT, _read_checkpoint, fingerprint_format2, model_fingerprint, read_checkpoint
from .loop import State, iterate, next_sections, solve_cases, solve_loads
from .mechanostat import PAPER, AdaptationParameters
from .observers import Checkpointing, Progress, Timer
from .record import (
    HISTORY_COLUMNS, TIMING_COLUMNS, AdaptationResult, _make_result, cortical_volume, history_csv,
    shell_areas, trabecular_lengths, trabeculae, trabecular_volume,
)
from .states import StatesLog

__all__ = ["adapt", "AdaptationResult", "CheckpointError", "CHECKPOINT_FORMAT", "HISTORY_COLUMNS", "TIMING_COLUMNS",
           "cortical_volume", "history_csv", "model_fingerprint", "read_checkpoint", "shell_areas",
           "trabecular_lengths", "trabeculae", "trabecular_volume"]


def _resumed(checkpoint, fingerprint: str, params: AdaptationParameters, log, format2_fingerprint=None):
    """The state, states log and elapsed wall time (s) of the run checkpointed in ``checkpoint``
    (``format2_fingerprint``: a function giving the run's fingerprint of checkpoint format 2)."""
    prev, prev_log = _read_checkpoint(checkpoint, fingerprint, format2_fingerprint)
    rows = [prev.row(i) for i in range(len(prev.history["iteration"]))]
    state = State(list(prev.bar_sections), list(prev.shell_sections), rows, (prev.bar_strain, prev.shell_strain),
                  prev.converged)
    done = rows[-1]["iteration"] if rows else -1
    if done > params.max_iterations:
        raise ParameterError(f"the checkpoint {checkpoint} holds {done} iterations, more than max_iterations = "
                             f"{params.max_iterations}: continue it with max_iterations >= {done}")
    if done == params.max_iterations:  # at the limit: the state computed for a higher one is not solved
        del state.bar_sections[len(rows):], state.shell_sections[len(rows):]
    # a finished-but-unconverged run continues if max_iterations has been raised
    if state.done and not state.converged and done < params.max_iterations:
        next_sections(state, params)
    # a one-file checkpoint continues with all its states in a new states file
    return state, prev_log or log, rows[-1]["wall_time_s"] if rows else 0.0


def adapt(structure, params: AdaptationParameters = PAPER, bar_radius=None, shell_thickness=None, *,
          checkpoint=None, resume: bool = False, progress: bool = True, desc: str = "adapting",
          cases=None, stimulus: str = "max", cycles=None, on_checkpoint=None) -> AdaptationResult:
    """Run the mechanostat iteration on ``structure`` until converged or ``params.max_iterations``.

    ``bar_radius`` (mm, scalar or (m,)) and ``shell_thickness`` (mm, scalar or (k,))
    are the starting sizes (default: ``params.initial_bar_radius`` / ``initial_shell_thickness``),
    snapped to sections. Bars get area π r²; a structure with beams instead of bars has its
    beams re-sized (radius; area and second moment follow) with their largest surface
    strain as the stimulus (:func:`trabeculae`). ``checkpoint``: path of a ``.npz`` written
    after every finished iteration; with ``resume=True`` an existing one is continued
    (a checkpoint of another model is refused with :class:`CheckpointError`, untouched).
    ``progress`` shows a tqdm bar. ``on_checkpoint(iteration)`` is called after every
    checkpoint write. The structure is left sized as the last state.

    ``cases`` (c, n, 6), or (c, n, d) forces only: several load cases (N, N·mm) solved each iteration with one
    factorisation instead of the structure's own loads; an element's stimulus is then
    ``stimulus`` ("max": the largest |strain| over the cases; "daily": the weighted power mean
    with ``cycles`` per day, see :func:`femurbook.method.stimulus.combine_strains`), the rule
    otherwise unchanged. Without ``cases`` the run is exactly the single-case one.
    """
    if not isinstance(params, AdaptationParameters):
        raise ParameterError("params must be an AdaptationParameters (e.g. femurbook.method.mechanostat.PAPER)")
    kind = trabeculae(structure)
    m, k = len(structure.blocks[kind]), len(structure.shells)
    if m == 0 and k == 0:
        raise FemurbookError("the structure has no bars, beams or shells to adapt")
    what = KINDS[kind].element
    r0 = positive_finite(f"bar_radius (mm, a scalar or one per {what})",
                         params.initial_bar_radius if bar_radius is None else bar_radius, m)
    t0 = positive_finite("shell_thickness (mm, a scalar or one per shell)",
                         params.initial_shell_thickness if shell_thickness is None else shell_thickness, k)
    b0 = params.bar_radius.section_index(r0) if m else np.zeros(0, np.int16)
    s0 = params.shell_thickness.section_index(t0) if k else np.zeros(0, np.int16)
    solve = solve_loads
    if cases is not None:  # the cases and their combination are part of what determines the run
        solve = solve_cases(cases, stimulus, cycles)
    fp = model_fingerprint(structure, params, b0, s0, cases, stimulus, cycles)

    state, elapsed = State([b0], [s0]), 0.0
    log = None if checkpoint is None else StatesLog.fresh(checkpoint, m + k)
    if resume and checkpoint is not None and Path(checkpoint).exists():
        state, log, elapsed = _resumed(checkpoint, fp, params, log, lambda: fingerprint_format2(
            structure, params, b0, s0, cases, stimulus, cycles))

    timer = Timer(elapsed)
    bar = Progress(params.max_iterations, max(state.solved - 1, 0), desc, progress)
    saving = None if checkpoint is None else Checkpointing(checkpoint, fp, log, params, on_checkpoint)
    try:
        iterate(structure, params, state, timer.solve(solve), [timer, bar] + ([saving] if saving else []))
    finally:
        bar.close()
        if saving is not None:
            saving.close(state)
    n = state.solved
    return _make_result(params, state.rows, state.bar_sections[:n], state.shell_sections[:n], state.strain,
                        state.converged, trabecular_lengths(structure), shell_areas(structure))
