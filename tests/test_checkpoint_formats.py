"""Checkpoints written by femurbook 0.6 (format 2, tests/data/) resume with this femurbook.

Each kept checkpoint holds the first iteration of a small run (tests/_format2_structures.py).
Resumed here, the run must end exactly where an uninterrupted run of this femurbook ends, and
continue in the current format; a checkpoint of another model is refused.
"""
from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

import _format2_structures as runs
from femurbook.errors import CheckpointError
from femurbook.method.adaptation import CHECKPOINT_FORMAT, adapt
from femurbook.method.checkpoint import _read_checkpoint
from femurbook.method.mechanostat import PAPER
from femurbook.method.record import TIMING_COLUMNS

DATA = Path(__file__).resolve().parent / "data"


def _copy(name: str, folder: Path) -> Path:
    for f in DATA.glob(f"format2-{name}.*"):
        shutil.copy(f, folder / f.name)
    return folder / f"format2-{name}.npz"


@pytest.mark.parametrize("name", sorted(runs.RUNS))
def test_a_format_2_checkpoint_resumes_to_the_uninterrupted_end(name, tmp_path):
    make, kwargs = runs.RUNS[name]
    ck = _copy(name, tmp_path)
    with np.load(ck) as z:
        assert str(z["format"]) == "femurbook-adaptation-checkpoint-2"
    resumed = adapt(make(), PAPER, checkpoint=ck, resume=True, progress=False, **kwargs())
    whole = adapt(make(), PAPER, progress=False, **kwargs())
    assert resumed.iterations == whole.iterations > runs.ITERATIONS
    np.testing.assert_array_equal(resumed.bar_sections, whole.bar_sections)
    np.testing.assert_array_equal(resumed.shell_sections, whole.shell_sections)
    for col, v in whole.history.items():
        if col not in TIMING_COLUMNS:
            np.testing.assert_array_equal(resumed.history[col], v, err_msg=col)
    with np.load(ck) as z:  # the run went on in the current format
        assert str(z["format"]) == CHECKPOINT_FORMAT
    assert _read_checkpoint(ck)[0].iterations == whole.iterations


@pytest.mark.parametrize("name", sorted(runs.RUNS))
def test_a_format_2_checkpoint_of_another_model_is_refused(name, tmp_path):
    make, kwargs = runs.RUNS[name]
    ck = _copy(name, tmp_path)
    before = ck.read_bytes()
    s = make()
    s.add_load([int(np.flatnonzero(~s.supports.all(axis=1))[0])], [0.0, 0.5, 0.0])  # one more load
    with pytest.raises(CheckpointError, match="written for a different model or different parameters; "
                                              "it was left untouched$"):
        adapt(s, PAPER, checkpoint=ck, resume=True, progress=False, **kwargs())
    assert ck.read_bytes() == before


def test_reading_a_format_2_checkpoint_checks_its_own_fingerprint(tmp_path):
    from femurbook.method.checkpoint import fingerprint_format2, model_fingerprint, read_checkpoint

    make, kwargs = runs.RUNS["beam-pair"]
    ck = _copy("beam-pair", tmp_path)
    res = read_checkpoint(ck)  # read without a check
    b0, s0 = res.bar_sections[0], res.shell_sections[0]
    fp = model_fingerprint(make(), PAPER, b0, s0)
    with pytest.raises(CheckpointError, match=r"is of femurbook-adaptation-checkpoint-2, which carries the "
                                              r"fingerprint of femurbook.method.checkpoint.fingerprint_format2: "
                                              r"give it as format2_fingerprint$"):
        read_checkpoint(ck, fp)
    old = fingerprint_format2(make(), PAPER, b0, s0)
    assert read_checkpoint(ck, fp, old).iterations == runs.ITERATIONS
    assert read_checkpoint(ck, fp, lambda: old).iterations == runs.ITERATIONS
    with pytest.raises(CheckpointError, match="written for a different model"):
        read_checkpoint(ck, fp, fp)


def test_the_current_format_needs_the_current_fingerprint(tmp_path):
    """A checkpoint of format 3 that carries a format-2 fingerprint is another run's."""
    make, kwargs = runs.RUNS["beam-pair"]
    ck = _copy("beam-pair", tmp_path)
    with np.load(ck) as z:
        data = {k: z[k] for k in z.files}
    data["format"] = np.array(CHECKPOINT_FORMAT)
    np.savez(ck, **data)
    with pytest.raises(CheckpointError, match="written for a different model"):
        adapt(make(), PAPER, checkpoint=ck, resume=True, progress=False, **kwargs())
