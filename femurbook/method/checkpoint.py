"""Checkpoints of a run: what identifies a run (:func:`model_fingerprint`), writing one
after every iteration, and reading one back (refusing another model's).

A checkpoint is an index (the ``.npz``, written atomically by :func:`femurbook.io.atomic_write`:
history, last strains, fingerprint) and a states file beside it to which each iteration
appends only its new states (:mod:`femurbook.method.states`), so no iteration writes the
whole history again. Checkpoints of the earlier one-file format (every state in the
``.npz``) are still read, and a run resumed from one continues in the current format.
"""
from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from ..errors import CheckpointError
from .mechanostat import AdaptationParameters
from .record import AdaptationResult, history_arrays, _atomic_savez, _read_npz, _result_from_arrays
from .states import StatesLog

CHECKPOINT_FORMAT = "femurbook-adaptation-checkpoint-2"
#: the formats read: the one-file format before (every state in the .npz) and the current one
CHECKPOINT_FORMATS_READ = ("femurbook-adaptation-checkpoint-1", CHECKPOINT_FORMAT)


def model_fingerprint(structure, params: AdaptationParameters, bar_sections0, shell_sections0) -> str:
    """SHA-256 of everything that determines a run: geometry, element kinds and formulations
    (a DKT checkpoint never resumes a DKMT run), supports, loads, material, parameters, start sizes.

    ``max_iterations`` is left out, so a run stopped at its limit can be resumed with a higher one.
    """
    h = hashlib.sha256()
    for arr in (structure.nodes, structure.bars, structure.shells, structure.loads, structure.supports,
                structure.bar_E, structure.shell_E, structure.shell_nu, bar_sections0, shell_sections0):
        a = np.ascontiguousarray(arr)
        h.update(str(a.shape).encode() + str(a.dtype).encode())
        h.update(a.tobytes())
    if len(getattr(structure, "beams", ())):  # beams as trabeculae (bar-only fingerprints are unchanged)
        for arr in (structure.beams, structure.beam_E, structure.beam_nu):
            a = np.ascontiguousarray(arr)
            h.update(b"beams" + str(a.shape).encode() + a.tobytes())
    d = params.to_dict()
    d.pop("max_iterations")
    h.update(json.dumps(d, sort_keys=True).encode())
    h.update(json.dumps(structure.formulation(), sort_keys=True).encode())
    return h.hexdigest()


def _write_checkpoint(path, fingerprint, log: StatesLog, params, rows, states_b, states_s, last_strain,
                      converged) -> None:
    """Append the states not yet in ``log``'s file, then replace the index atomically."""
    m, k = len(last_strain[0]), len(last_strain[1])
    new = range(log.rows, len(states_b))
    log.append(np.array([np.concatenate([states_b[j], states_s[j]]) for j in new], dtype=np.int16
                        ).reshape(len(new), m + k))
    arrays = {f"history_{c}": v for c, v in history_arrays(rows).items()}
    arrays.update(params=np.array(json.dumps(params.to_dict())), bar_strain=last_strain[0],
                  shell_strain=last_strain[1], converged=np.array(converged), bar_count=np.array(m),
                  format=np.array(CHECKPOINT_FORMAT), fingerprint=np.array(fingerprint), **log.index())
    _atomic_savez(Path(path), arrays)
    log.remove_other()


def read_checkpoint(path, fingerprint: str | None = None) -> AdaptationResult:
    """Load a checkpoint; with ``fingerprint``, refuse one written for another model or parameters."""
    return _read_checkpoint(path, fingerprint)[0]


def _read_checkpoint(path, fingerprint: str | None = None) -> tuple[AdaptationResult, StatesLog | None]:
    """The checkpoint's result and its states log (None for the one-file format)."""
    data = _read_npz(path)
    fmt = str(data.get("format", ""))
    if fmt not in CHECKPOINT_FORMATS_READ:
        raise CheckpointError(f"{path} is not a femurbook adaptation checkpoint")
    if fingerprint is not None and str(data["fingerprint"]) != fingerprint:
        raise CheckpointError(
            f"checkpoint {path} was written for a different model or different parameters; "
            "it was left untouched"
        )
    log = None
    try:
        if fmt == CHECKPOINT_FORMAT:
            log, states = StatesLog.read(path, data, CheckpointError)
            m = int(data["bar_count"])
            data.update(bar_sections=states[:, :m], shell_sections=states[:, m:], bar_length=None, shell_area=None)
        res = _result_from_arrays(data)
    except CheckpointError:
        raise
    except Exception as exc:
        raise CheckpointError(f"checkpoint {path} is corrupted ({exc})") from None
    n = len(res.history["iteration"])
    if (any(len(v) != n for v in res.history.values()) or len(res.bar_sections) not in (n, n + 1)
            or len(res.shell_sections) != len(res.bar_sections)):
        raise CheckpointError(f"checkpoint {path} is corrupted (history and states disagree in length)")
    return res, log
