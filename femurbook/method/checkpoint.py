"""Checkpoints of a run: what identifies a run (:func:`model_fingerprint`), writing one
after every iteration, and reading one back (refusing another model's).

A checkpoint is an index (the ``.npz``, written atomically by :func:`femurbook.io.atomic_write`:
history, last strains, fingerprint) and a states file beside it to which each iteration
appends only its new states (:mod:`femurbook.method.states`), so no iteration writes the
whole history again.

Formats read: 1 (one file, every state in the ``.npz``), 2 (index and states file) and 3
(format 2's files, with the fingerprint of :func:`model_fingerprint`: the structure's blocks
as named arrays). Formats 1 and 2 carry the fingerprint of :func:`fingerprint_format2`, and a
run resumed from one continues in format 3.
"""
from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from ..errors import CheckpointError
from ..fe.elements import KINDS
from ..hashing import named_arrays_sha256
from .mechanostat import AdaptationParameters
from .record import AdaptationResult, history_arrays, _atomic_savez, _read_npz, _result_from_arrays
from .states import StatesLog

CHECKPOINT_FORMAT = "femurbook-adaptation-checkpoint-3"
#: the formats read (see the module docstring)
CHECKPOINT_FORMATS_READ = ("femurbook-adaptation-checkpoint-1", "femurbook-adaptation-checkpoint-2", CHECKPOINT_FORMAT)
#: the formats of one index and one states file
_LOGGED = CHECKPOINT_FORMATS_READ[1:]


def _parameters(params: AdaptationParameters) -> str:
    """The parameters as JSON, without ``max_iterations`` (a run stopped at its limit resumes
    with a higher one)."""
    d = params.to_dict()
    d.pop("max_iterations")
    return json.dumps(d, sort_keys=True)


def _text(s: str) -> np.ndarray:
    return np.frombuffer(s.encode(), dtype=np.uint8)


def model_fingerprint(structure, params: AdaptationParameters, bar_sections0, shell_sections0, cases=None,
                      stimulus: str = "max", cycles=None) -> str:
    """SHA-256 of everything that determines a run, as named arrays: nodes, supports, loads,
    every block (connectivity and values; an adapted kind's size comes from the start sections),
    the shells' formulation (a DKT checkpoint never resumes a DKMT run), the parameters
    (``max_iterations`` left out), the start sections, and the load cases with their stimulus
    and cycles when a run has several."""
    named = [("nodes", structure.nodes), ("supports", structure.supports), ("loads", structure.loads)]
    for kind, cls in KINDS.items():
        block = structure.blocks[kind]
        if len(block):
            named.append((f"{kind}/conn", block.conn))
            named += [(f"{kind}/{v}", block.values[v]) for v in cls.values[1 if cls.adapted else 0:]]
    named += [("formulation", _text(json.dumps(structure.formulation(), sort_keys=True))),
              ("parameters", _text(_parameters(params))),
              ("bar_sections0", bar_sections0), ("shell_sections0", shell_sections0)]
    if cases is not None:
        named += [("cases", np.asarray(cases, float)),
                  ("stimulus", _text(json.dumps([stimulus, None if cycles is None else [float(c) for c in cycles]])))]
    return named_arrays_sha256(named)


def fingerprint_format2(structure, params: AdaptationParameters, bar_sections0, shell_sections0, cases=None,
                        stimulus: str = "max", cycles=None) -> str:
    """The fingerprint checkpoints of formats 1 and 2 carry, so that a run checkpointed in
    them resumes: the arrays without names, beams after a marker, solids inside the
    formulation's description, the cases hashed over the model's fingerprint."""
    h = hashlib.sha256()
    for arr in (structure.nodes, structure.bars, structure.shells, structure.loads, structure.supports,
                structure.bar_E, structure.shell_E, structure.shell_nu, bar_sections0, shell_sections0):
        a = np.ascontiguousarray(arr)
        h.update(str(a.shape).encode() + str(a.dtype).encode())
        h.update(a.tobytes())
    if len(structure.beams):
        for arr in (structure.beams, structure.beam_E, structure.beam_nu):
            a = np.ascontiguousarray(arr)
            h.update(b"beams" + str(a.shape).encode() + a.tobytes())
    h.update(_parameters(params).encode())
    formulation = {"dim": structure.dim, "bars": len(structure.bars), "shells": len(structure.shells),
                   "membrane": structure.membrane, "bending": structure.bending}
    if len(structure.beams):
        formulation["beams"] = len(structure.beams)
    if len(structure.solids):
        hs = hashlib.sha256()
        for a in (structure.solids, structure.solid_E, structure.solid_nu):
            hs.update(np.ascontiguousarray(a).tobytes())
        formulation.update(solids=len(structure.solids), solid_nodes=structure.solids.shape[1],
                           solids_sha256=hs.hexdigest())
    h.update(json.dumps(formulation, sort_keys=True).encode())
    if cases is None:
        return h.hexdigest()
    cases = np.asarray(cases, float)
    hc = hashlib.sha256(h.hexdigest().encode() + np.ascontiguousarray(cases).tobytes() + str(cases.shape).encode())
    hc.update(json.dumps([stimulus, None if cycles is None else [float(c) for c in cycles]]).encode())
    return hc.hexdigest()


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


def read_checkpoint(path, fingerprint: str | None = None, format2_fingerprint=None) -> AdaptationResult:
    """Load a checkpoint; with ``fingerprint`` (:func:`model_fingerprint`), refuse one written for
    another model or parameters. A checkpoint of format 1 or 2 carries the run's
    :func:`fingerprint_format2`: give it as ``format2_fingerprint`` (a string, or a function
    returning it) to check one of those."""
    return _read_checkpoint(path, fingerprint, format2_fingerprint)[0]


def _read_checkpoint(path, fingerprint: str | None = None, format2_fingerprint=None
                     ) -> tuple[AdaptationResult, StatesLog | None]:
    """The checkpoint's result and its states log (None for the one-file format).
    ``format2_fingerprint``: the run's :func:`fingerprint_format2` (or a function giving it),
    which a checkpoint of format 1 or 2 must carry."""
    data = _read_npz(path)
    fmt = str(data.get("format", ""))
    if fmt not in CHECKPOINT_FORMATS_READ:
        raise CheckpointError(f"{path} is not a femurbook adaptation checkpoint")
    if fingerprint is not None and fmt != CHECKPOINT_FORMAT:
        if format2_fingerprint is None:
            raise CheckpointError(f"checkpoint {path} is of {fmt}, which carries the fingerprint of "
                                  "femurbook.method.checkpoint.fingerprint_format2: give it as format2_fingerprint")
        fingerprint = format2_fingerprint() if callable(format2_fingerprint) else format2_fingerprint
    if fingerprint is not None and str(data["fingerprint"]) != fingerprint:
        raise CheckpointError(
            f"checkpoint {path} was written for a different model or different parameters; "
            "it was left untouched"
        )
    log = None
    try:
        if fmt in _LOGGED:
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
