"""What watches the loop of :mod:`femurbook.method.loop` without changing it: where the time goes,
a progress bar, and the checkpoint written after every iteration.

An observer is called after every step with the run's :class:`~femurbook.method.loop.State` and
the row just recorded; it may add the columns it owns (the ``*_time_s`` ones) to the row but
never changes a section or a strain.
"""
from __future__ import annotations

import time

from ..errors import FemurbookError
from .checkpoint import _write_checkpoint

#: the solver's own split of a solve (``Result.timings`` keys), each written to the column ``<key>_time_s``
SOLVER_TIMINGS = ("assembly", "factor", "substitution", "recovery", "pattern", "analysis", "numeric_factor")


class Timer:
    """The wall times of a run (s): ``solve`` wraps a solve strategy to time it (and copy the solver's
    own split), the call after a step times the update. ``elapsed``: the time of the sessions before."""

    def __init__(self, elapsed: float = 0.0):
        self.start = time.perf_counter() - elapsed
        self.solved_at = self.start

    def solve(self, strategy):
        def timed(structure):
            t = time.perf_counter()
            result, entries = strategy(structure)
            self.solved_at = time.perf_counter()
            entries = dict(entries, solve_time_s=self.solved_at - t, wall_time_s=self.solved_at - self.start)
            entries.update({f"{k}_time_s": float(result.timings.get(k, float("nan"))) for k in SOLVER_TIMINGS})
            return result, entries
        return timed

    def __call__(self, state, row) -> None:
        row["update_time_s"] = time.perf_counter() - self.solved_at


class Progress:
    """A tqdm bar over the iterations: effective bars and the share of bars unchanged."""

    def __init__(self, total: int, initial: int, desc: str, enabled: bool):
        from tqdm.auto import tqdm

        self.bar = tqdm(total=total, initial=initial, desc=desc, unit="it", disable=not enabled, leave=True)

    def __call__(self, state, row) -> None:
        if row["iteration"] > 0:
            self.bar.update(1)
        self.bar.set_postfix(effective_bars=row["effective_bars"],
                             unchanged=f"{row['bars_unchanged']:.3f}" if row["iteration"] else "-")

    def close(self) -> None:
        self.bar.close()


class Checkpointing:
    """The checkpoint after every step (:func:`femurbook.method.checkpoint._write_checkpoint`), then
    ``on_checkpoint(iteration)``. A row's own write time is known only after the write: :meth:`close`
    writes the last checkpoint again with it."""

    def __init__(self, path, fingerprint: str, log, params, on_checkpoint=None):
        self.path, self.fingerprint, self.log, self.params = path, fingerprint, log, params
        self.on_checkpoint = on_checkpoint
        self.untimed = -1  # the number of rows of the last write, whose last row lacks its write time

    def _write(self, state) -> None:
        _write_checkpoint(self.path, self.fingerprint, self.log, self.params, state.rows, state.bar_sections,
                          state.shell_sections, state.strain, state.converged)

    def __call__(self, state, row) -> None:
        t = time.perf_counter()
        self._write(state)
        row["checkpoint_time_s"] = time.perf_counter() - t
        self.untimed = len(state.rows)
        if self.on_checkpoint is not None:
            self.on_checkpoint(row["iteration"])

    def close(self, state) -> None:
        """Write the last checkpoint again, now with its own write time (a failure keeps the one before)."""
        if self.untimed == len(state.rows):
            try:
                self._write(state)
            except FemurbookError:
                pass  # e.g. the disk filled up: the checkpoint written before stays valid
