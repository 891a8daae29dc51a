"""The study's runs on ``dask.distributed``: one task per run, each in its own checkpointed
folder ``run-NNN/`` with a ``status.json``.

:func:`execute_run` is the task a worker executes: the run's femur model and parameters, then
:func:`femurbook.pipeline.run.run_femur` (a folder with a checkpoint resumes, a finished one is
skipped); a failing run is recorded with its error and never raises. :func:`run_study` starts
a ``LocalCluster`` (one single-thread worker per core, the solver's BLAS/MKL threads set to
match) or connects to a scheduler, submits the unfinished runs, prints progress lines with an
ETA and writes the table (:mod:`.table`), also when it is stopped. Without Dask installed, a
local study runs on a pool of worker processes of the standard library (:class:`LocalPool`),
with the same tasks, folders and table; only a remote scheduler needs Dask.
"""
from __future__ import annotations

import concurrent.futures
import contextlib
import errno
import json
import multiprocessing
import os
import platform
import time
import traceback
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from ...errors import FemurbookError
from ...io import FolderLock, OutputError, _explain, check_writable
from ..output import json_default, remove_if_empty, write_json
from .catalogue import StudyError, calcar_thickness
from .spec import STUDY_FORMAT, Study, _describe, load_study, params_for
from .table import _now, collect, cpu_model, run_state, write_outputs


def model_for(cfg: dict):
    """The run's femur model: LLP26 (shape modes) or the surface, at the edge, with k neighbours and scaled loads."""
    from dataclasses import replace

    from ...femur import model as femur
    from ...method.network import knn_bars
    from ..run import QUICK_EDGE

    edge = cfg["edge"] if cfg["edge"] is not None else (QUICK_EDGE if cfg["quick"] else None)
    model = femur.build_model(edge=edge, surface=cfg["surface"] or None, units=cfg["units"], side=cfg["side"],
                              modes=cfg["modes"] or None)
    if cfg["k"] != femur.K_NEIGHBOURS:
        bars = knn_bars(model.nodes, cfg["k"])
        model = replace(model, bars=bars, bar_radius=np.full(len(bars), femur.INITIAL_RADIUS),
                        info=dict(model.info, bars=int(len(bars)), k=cfg["k"]))
    if cfg["load_scale"] != 1.0:
        model = replace(model, load_forces=model.load_forces * cfg["load_scale"])
    return model, edge


def finished(folder) -> tuple[bool, str | None]:
    """(whether the run in ``folder`` is finished with readable results, why not when its folder
    holds results that cannot be read).

    A run is finished when its ``status.json`` says "done" and its ``summary.json`` is a readable
    JSON table. A "done" run whose summary is missing or damaged is not, nor one whose
    ``status.json`` is damaged; the reason says which.
    """
    folder = Path(folder)
    status = folder / "status.json"
    state = run_state(folder).get("state")
    if state == "missing":
        return False, ("its status.json is unreadable" if status.exists() else None)
    if state != "done":
        return False, None
    try:
        summary = json.loads((folder / "summary.json").read_text())
    except FileNotFoundError:
        return False, "it finished, but its summary.json is missing"
    except (OSError, ValueError):
        return False, "it finished, but its summary.json is unreadable"
    if not isinstance(summary, dict):
        return False, "it finished, but its summary.json is unreadable"
    return True, None


def _disk_full(exc: BaseException) -> bool:
    """Whether ``exc`` (or what caused it) is a full disk or an exhausted quota."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        if isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EDQUOT):
            return True
        exc = exc.__cause__ or exc.__context__
    return False


def _disk_full_message(exc: BaseException, what: str) -> str:
    """The disk-full error of a study: what could not be written and how to continue (a plain restart)."""
    head = str(exc).split(";")[0] if isinstance(exc, OutputError) else f"the disk is full ({exc})"
    return (f"{head}; free some space (or choose another --out) and start the same femurbook study command "
            f"again: {what}")


def _start_fresh_or_resume(folder: Path) -> tuple[bool, bool, str | None]:
    """(resume, force, note) for a run folder: resume from a readable checkpoint; start afresh,
    replacing the run's own files, when what it holds cannot be resumed (and say why)."""
    from ...method.checkpoint import read_checkpoint
    from ..run import RUN_FILES

    present = [f for f in RUN_FILES if (folder / f).exists()]
    if not present:
        return False, False, None
    ckpt = folder / "checkpoint.npz"
    if not ckpt.exists():
        return False, True, f"no checkpoint beside {', '.join(present[:3])}: started afresh"
    try:
        read_checkpoint(ckpt)
    except FemurbookError as exc:
        return False, True, f"its checkpoint is unreadable ({str(exc).split(';')[0]}): started afresh"
    return True, False, None


def execute_run(run_id: str, cfg: dict, folder: str) -> dict:
    """Run one study run in ``folder`` (the task a Dask worker executes); never raises.

    A finished folder (status "done" and a readable summary.json) is left alone; a folder with a
    readable checkpoint is resumed; one whose files cannot be resumed (a damaged checkpoint) starts
    afresh, and the result's "note" says so. Returns {"id", "state": "done"|"failed", "error",
    "time_s", "skipped", "note"}.
    """
    from ..options import STUDY_CHOICES, parse_cycles
    from ..run import run_femur

    folder = Path(folder)
    t0 = time.perf_counter()
    if finished(folder)[0]:
        return {"id": run_id, "state": "done", "error": None, "time_s": 0.0, "skipped": True, "note": None}
    note = None
    try:
        folder.mkdir(parents=True, exist_ok=True)
        write_json(folder / "status.json", {"state": "running", "started": _now(), "host": platform.node(),
                                             "pid": os.getpid()})
        if cfg.get("implant"):
            return _execute_implant_run(run_id, cfg, folder, t0)
        model, edge = model_for(cfg)
        from ...method import presets
        from ...method.mechanostat import PAPER

        params = params_for(cfg, presets.parameters(cfg["preset"]) if cfg.get("preset") else PAPER)
        resume, force, note = _start_fresh_or_resume(folder)
        with open(folder / "log.txt", "a") as log:
            def say(msg):
                print(msg, file=log, flush=True)

            if note:
                say(f"study: {note}")
            summary = run_femur(out=folder, edge=edge, quick=cfg["quick"], resume=resume, force=force,
                                progress=False, params=params, model=model, make_figures=cfg["figures"], log=say,
                                loads=cfg["loads"] or None, cycles=parse_cycles(cfg["cycles"]) if cfg["cycles"] else None,
                                **{name: cfg[name] for name in STUDY_CHOICES})
        if cfg.get("preset"):
            summary["preset"] = cfg["preset"]
        summary["calcar_mm"] = calcar_thickness(model.nodes, model.shells,
                                                _converged_thickness(folder), model.landmarks)
        write_json(folder / "summary.json", summary)
        state = {"state": "done", "finished": _now(), "time_s": time.perf_counter() - t0}
        write_json(folder / "status.json", state)
        return {"id": run_id, "state": "done", "error": None, "time_s": state["time_s"], "skipped": False,
                "note": note}
    except Exception as exc:  # recorded, reported; the other runs go on
        err = (_disk_full_message(exc, "this run resumes from its last checkpoint") if _disk_full(exc)
               else f"{type(exc).__name__}: {exc}")
        try:
            write_json(folder / "status.json", {"state": "failed", "error": err, "finished": _now(),
                                                 "traceback": traceback.format_exc()})
        except Exception:  # a full disk: the run stays unfinished, and a restart runs it again
            pass
        return {"id": run_id, "state": "failed", "error": err, "time_s": time.perf_counter() - t0,
                "skipped": False, "note": note}


def _execute_implant_run(run_id: str, cfg: dict, folder: Path, t0: float) -> dict:
    """An implant run (:func:`femurbook.pipeline.operated.run_operated`): the operated quick femur
    beside the intact one; its summary.json holds the zone changes as ``gruen.<zone>.<part>_change_pct``."""
    from ...femur.stem_spec import read_stem_spec
    from ...method import presets
    from ...method.mechanostat import PAPER
    from ..operated import run_operated

    spec = read_stem_spec(None if cfg["implant"] == "default" else cfg["implant"])
    changes = {k: v for k, v in (("E", cfg["stem_E"]), ("length", cfg["stem_length"])) if v is not None}
    spec = spec.with_stem(**changes)
    params = params_for(cfg, presets.parameters(cfg["preset"]) if cfg.get("preset") else PAPER)
    with open(folder / "log.txt", "a") as log:
        def say(msg):
            print(msg, file=log, flush=True)

        result = run_operated(spec, out=folder, force=True, params=params, progress=False,
                              make_figures=cfg["figures"], log=say)
    rows = dict(result["zones"], all=result["totals"])
    summary = {"iterations": result["operated"]["iterations"], "converged": int(result["operated"]["converged"]),
               "nodes": result["operated"]["nodes"], "total_bars": result["operated"]["bars"],
               "total_shells": result["operated"]["shells"], "implant": result["stem"],
               "wall_time_s": result["times_s"]["wall"],
               "gruen": {z: {f"{p}_change_pct": row[p]["change_pct"] for p in ("total", "trabecular", "cortical")}
                         for z, row in rows.items()}}
    write_json(folder / "summary.json", summary)
    state = {"state": "done", "finished": _now(), "time_s": time.perf_counter() - t0}
    write_json(folder / "status.json", state)
    return {"id": run_id, "state": "done", "error": None, "time_s": state["time_s"], "skipped": False, "note": None}


def _converged_thickness(folder: Path) -> np.ndarray:
    from ...method.record import AdaptationResult

    return AdaptationResult.load(folder / "converged.npz").shell_thickness


#: the protocols of a Dask scheduler address
_PROTOCOLS = ("tcp", "tls", "ws", "wss", "ucx", "inproc")


def check_scheduler_address(address) -> str:
    """``address`` if it is a Dask scheduler address (``tcp://HOST:PORT``); else :class:`StudyError`."""
    hint = "expected tcp://HOST:PORT, e.g. tcp://10.0.0.5:8786 (the address `dask scheduler` prints)"
    if not isinstance(address, str) or not address.strip():
        raise StudyError(f"--scheduler {address!r} is not a scheduler address: {hint}")
    from distributed.comm.addressing import parse_address, parse_host_port

    try:
        protocol, location = parse_address(address)
        if protocol not in _PROTOCOLS:
            raise ValueError(f"unknown protocol {protocol!r} (known: {', '.join(_PROTOCOLS)})")
        if protocol != "inproc":
            host, port = parse_host_port(location)
            if not host:
                raise ValueError("no host")
            if not 0 < int(port) < 65536:
                raise ValueError(f"port {port} is not between 1 and 65535")
    except (ValueError, TypeError) as exc:
        raise StudyError(f"--scheduler {address!r} is not a scheduler address ({exc}): {hint}") from None
    return address


def dask_installed() -> bool:
    """True if ``dask.distributed`` can be imported (the ``dask[distributed]`` package)."""
    try:
        import dask  # noqa: F401
        import distributed  # noqa: F401
    except ImportError:
        return False
    return True


def _solver_threads_env(threads) -> dict:
    """The environment that sets a worker's BLAS/MKL/OpenMP threads before it imports numpy."""
    return {v: str(threads) for v in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")}


class LocalPool:
    """A local pool of ``workers`` fresh worker processes with the few calls of a Dask client a study
    makes (``submit``, ``run``, ``scheduler_info``, ``close``): the study's executor without Dask."""

    def __init__(self, workers: int, threads: int = 1):
        self.workers = workers
        self._env = _solver_threads_env(threads)
        self._pool = concurrent.futures.ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))

    @contextlib.contextmanager
    def _worker_env(self):
        """The workers' thread settings in the environment while workers may start (they inherit it)."""
        saved = {k: os.environ.get(k) for k in self._env}
        os.environ.update(self._env)
        try:
            yield
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v

    def submit(self, fn, *args, key=None, pure=None):
        with self._worker_env():
            return self._pool.submit(fn, *args)

    def run(self, fn):
        """``fn()`` on one worker, as {name: result} (Dask's ``Client.run`` runs it on every worker)."""
        return {"local": self.submit(fn).result()}

    def scheduler_info(self):
        return {"workers": {f"local-{i}": {} for i in range(self.workers)}}

    def close(self):
        self._pool.shutdown(wait=True, cancel_futures=True)


def _wait_first(pending, timeout):
    """(finished, still pending) of Dask or local futures, waiting at most ``timeout`` s for the first."""
    if all(isinstance(f, concurrent.futures.Future) for f in pending):
        done, rest = concurrent.futures.wait(pending, timeout=timeout, return_when=concurrent.futures.FIRST_COMPLETED)
        return set(done), set(rest)
    from distributed import wait

    try:
        done, rest = wait(pending, timeout=timeout, return_when="FIRST_COMPLETED")
    except TimeoutError:
        return set(), set(pending)
    return set(done), set(rest)


def _start_client(scheduler, workers, threads):
    """A distributed.Client: to ``scheduler``, or to a new LocalCluster of ``workers`` single-thread workers;
    without Dask, a :class:`LocalPool` of ``workers`` processes (a scheduler then needs Dask)."""
    n = workers or (len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count())
    if not dask_installed():
        if scheduler:
            raise StudyError(f"--scheduler {scheduler} needs Dask, which is not installed: "
                             "pip install 'dask[distributed]', or leave out --scheduler to run on this machine")
        return LocalPool(n, threads), None
    import dask
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            return Client(scheduler, timeout="20s"), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise StudyError(f"cannot reach the Dask scheduler at {scheduler}: {exc}; nothing was written") from None
    # the solver's threads: set in each worker's environment before it imports numpy
    env = _solver_threads_env(threads)
    with dask.config.set({f"distributed.nanny.pre-spawn-environ.{k}": v for k, v in env.items()}):
        cluster = LocalCluster(n_workers=n, threads_per_worker=threads, processes=True, dashboard_address=":0",
                               silence_logs=40)
    return Client(cluster), cluster


class StudyLock(FolderLock):
    """The lock of a study folder: the run folder's lock (:class:`femurbook.io.FolderLock`, the same
    ``.femurbook.lock`` file), held by the study's process while it runs; a second study, or a run,
    on that folder is refused."""

    def _refuse(self, pid) -> OutputError:
        return OutputError(f"another femurbook study or run (PID {pid}) is writing to {self.folder}/; nothing "
                           "was changed: wait for it to finish, or choose another --out")


def check_study_folder(study: Study, out) -> bool:
    """Check ``out`` can hold ``study`` without changing it: True if it holds this same study
    (a restart), False if it holds none; :class:`StudyError` if it holds another study or a
    damaged ``study.json``."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise StudyError(f"--out {out} exists and is not a folder")
    f = out / "study.json"
    if not f.exists():
        return False
    try:
        old = json.loads(f.read_text())
        if not isinstance(old, dict) or old.get("format") != STUDY_FORMAT:
            raise ValueError("not a femurbook study record")
    except (OSError, ValueError) as exc:
        reason = "not UTF-8" if isinstance(exc, UnicodeDecodeError) else str(exc).split(":")[0]
        raise StudyError(f"{f} is damaged ({reason}); nothing was changed. If {study.source} is the study this "
                         f"folder holds, move that file aside (e.g. to study.json.damaged) and run again: the "
                         "finished runs are kept; otherwise choose another --out") from None
    if old != json.loads(json.dumps(study.to_dict(), default=json_default)):
        raise StudyError(f"{out}/ holds another study (its study.json differs from {study.source}); "
                         "nothing was changed. Choose another --out, or delete that folder")
    return True


def prepare_study_folder(study: Study, out) -> Path:
    """Create ``out`` or check it holds this same study (a restart); refuse another study's folder
    or a damaged one (:func:`check_study_folder`). Writes ``study.json`` when it is new."""
    out = Path(out)
    if not check_study_folder(study, out):
        out.mkdir(parents=True, exist_ok=True)
        write_json(out / "study.json", study.to_dict())
    return out


def run_study(study, out, scheduler=None, workers=None, threads: int = 1, log=print) -> dict:
    """Run every unfinished run of ``study`` (a :class:`Study` or a path) as a Dask task; write the table.

    Returns {"table": list of row dicts, "done", "failed" (run id -> error), "skipped", "redone", "out"};
    "done" and "failed" count the table's rows. ``scheduler``: address of an existing Dask scheduler;
    otherwise a LocalCluster of ``workers`` processes (default one per core) with ``threads`` threads each.
    Everything is checked before anything is written: the study file whole, the scheduler address,
    the folder (another study's, a damaged one, one another study is writing to: refused). The
    folder is locked while the study runs. A run whose folder says "done" but whose results
    cannot be read is run again, and the log says so.
    """
    if not isinstance(study, Study):
        study = load_study(study)
    if scheduler is not None:
        check_scheduler_address(scheduler)
        if not dask_installed():
            raise StudyError(f"--scheduler {scheduler} needs Dask, which is not installed; nothing was written: "
                             "pip install 'dask[distributed]', or leave out --scheduler to run on this machine")
    for name, v in (("workers", workers), ("threads", threads)):
        if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < 1):
            raise StudyError(f"{name} must be a whole number >= 1, got {v!r}")
    out = Path(out)
    check_study_folder(study, out)
    try:
        return _run_in(study, out, scheduler, workers, threads, log)
    except OutputError as exc:
        if _disk_full(exc):
            raise OutputError(_disk_full_message(exc, "finished runs are kept and the unfinished ones resume")) from exc
        raise


def _run_in(study: Study, out: Path, scheduler, workers, threads, log) -> dict:
    """The study in ``out``, created if needed and locked while it runs (and removed again if
    this call created it and nothing was written into it)."""
    check_writable(out)
    created = [d for d in (out, *out.parents) if not d.exists()]  # folders this study makes, deepest first
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise _explain(err, out, "create the folder") from err
    lock = StudyLock(out)
    try:
        lock.acquire()
    except FemurbookError:
        remove_if_empty(created)
        raise
    try:
        return _run_locked(study, out, scheduler, workers, threads, log)
    finally:
        lock.release()
        remove_if_empty(created)


def _run_locked(study: Study, out: Path, scheduler, workers, threads, log) -> dict:
    known = check_study_folder(study, out)  # again, now that the folder is ours
    todo, skipped, redone = [], 0, []
    for run in study.runs:
        ok, why = finished(out / run.id)
        if ok:
            skipped += 1
        else:
            todo.append(run)
            if why:
                redone.append(run.id)
                log(f"{run.id}: {why}; running it again")
    n = len(study.runs)
    log(f"study {study.name}: {n} runs ({study.design} design), {skipped} already finished, {len(todo)} to run"
        + (f" ({len(redone)} again: results unreadable)" if redone else ""))
    times, worker_cpus = [], None
    done = skipped
    failed_now = 0
    if todo:
        client, cluster = _start_client(scheduler, workers, threads)
        try:
            if not known:
                write_json(out / "study.json", study.to_dict())
            n_workers = max(1, len(client.scheduler_info()["workers"]))
            worker_cpus = sorted(set(client.run(cpu_model).values()))
            where = scheduler or (f"a local cluster of {n_workers} workers x {threads} thread" if cluster is not None
                                  else f"a local pool of {n_workers} worker processes (Dask is not installed)")
            log(f"running on {where}")
            futures = {}
            for run in todo:
                folder = out / run.id
                if folder.is_dir():
                    write_json(folder / "status.json", {"state": "queued"})
                fut = client.submit(execute_run, run.id, study.run_config(run), str(folder.resolve()),
                                    key=f"femurbook-{study.name}-{run.id}-{time.time_ns()}", pure=False)
                futures[fut] = run
            pending, last = set(futures), None
            while pending:
                finished_now, pending = _wait_first(pending, timeout=2.0)
                for fut in finished_now:
                    run = futures[fut]
                    try:
                        res = fut.result()
                    except Exception as exc:  # the worker died (out of memory?) or the task was lost
                        res = {"state": "failed", "error": f"the worker running it was lost ({type(exc).__name__}: "
                                                          f"{exc})", "time_s": float("nan")}
                        write_json(out / run.id / "status.json", {"state": "failed", "error": res["error"]})
                    note = f"; {res['note']}" if res.get("note") else ""
                    if res["state"] == "done":
                        done += 1
                        times.append(res["time_s"])
                        log(f"{run.id} done in {res['time_s']:.0f} s ({_describe(run.values)}{note})")
                    else:
                        failed_now += 1
                        log(f"{run.id} FAILED ({_describe(run.values)}{note}): {res['error']}")
                running, spent = _running(out / futures[f].id for f in pending)
                line = _progress(n, done, running, failed_now, len(pending), times, n_workers, spent)
                if finished_now or line.split(",")[:3] != (last or "").split(",")[:3]:
                    log(line)
                    last = line
        except KeyboardInterrupt:  # stopped (Ctrl-C, SIGTERM): the table of what finished, then stop
            write_outputs(study, out, collect(study, out), scheduler=scheduler, worker_cpus=worker_cpus)
            log(f"study {study.name} interrupted: the table in {out}/ holds the runs finished so far")
            raise
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    elif not known:
        write_json(out / "study.json", study.to_dict())
    table = collect(study, out)
    write_outputs(study, out, table, scheduler=scheduler, worker_cpus=worker_cpus)
    # the counts are the table's: a run the table cannot read is not counted as done
    failed = {r["run"]: r["error"] or r["state"] for r in table if r["state"] != "done"}
    done = len(table) - len(failed)
    log(f"study {study.name}: {done} of {n} runs done, {len(failed)} failed; table in {out}/table.csv")
    return {"table": table, "done": done, "failed": failed, "skipped": skipped, "redone": redone, "out": out}


def _progress(n, done, running, failed, pending, times, workers, spent) -> str:
    """'runs: 3/8 done, 2 running, 1 failed, ETA 4 min'.

    ETA: the ``pending`` runs (queued and running) at the mean time of the runs finished in this
    session, less the time ``spent`` so far on the running ones, shared by the ``workers``.
    """
    if times:
        eta = max(0.0, (pending * float(np.mean(times)) - spent) / workers)
        eta_s = f"ETA {eta / 60:.0f} min" if eta >= 90 else f"ETA {eta:.0f} s"
    else:
        eta_s = "ETA after the first run"
    return f"runs: {done}/{n} done, {running} running, {failed} failed, {eta_s}"


def _running(folders) -> tuple[int, float]:
    """(number of runs whose status is "running", seconds spent on them so far)."""
    count, spent, now = 0, 0.0, datetime.now(timezone.utc)
    for f in folders:
        st = run_state(f)
        if st.get("state") == "running":
            count += 1
            try:
                spent += max(0.0, (now - datetime.fromisoformat(st["started"])).total_seconds())
            except (KeyError, ValueError, TypeError):
                pass
    return count, spent


