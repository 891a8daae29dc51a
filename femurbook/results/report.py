"""What ``femurbook run`` writes about the femur in 3D: the picture, the animation, and
their lines in ``results.md`` (or why there are none).

Drawing them takes longer than the rest of a run's output, so the run asks first what it will
write (:func:`planned`: is there OpenGL?), writes ``results.md`` and ``summary.json`` with those
lines, and only then draws (:func:`draw`), re-writing the two files if drawing failed;
:func:`run_outputs` does both in one call.
"""
from __future__ import annotations

from pathlib import Path

from .opengl import unavailable
from .render import animation, render_result


PICTURE = "femur_3d.png"
ANIMATION = "adaptation.gif"
#: each 3D file in words, for the lines written before it exists
WHAT = {PICTURE: "the 3D picture", ANIMATION: "the animation"}


def planned(result, log=print, probe=None) -> dict:
    """The 3D files a run will write for ``result`` (:func:`draw` writes them), known before
    they are drawn, so ``results.md`` can list them first: ``{"files": [PICTURE, ANIMATION],
    "skipped": None, "animation_frames": one per state}``, or ``{"files": [], "skipped": reason}``
    where there is no OpenGL (said in one line; ``probe``: the test render already started)."""
    reason = unavailable(probe)
    if reason:
        log(f"3D picture and animation skipped: {reason}")
        return {"files": [], "skipped": reason}
    return {"files": [PICTURE, ANIMATION], "skipped": None, "animation_frames": len(result.bar_sections)}


def pending(info: dict) -> dict:
    """What ``summary.json`` and ``results.md`` say of the 3D files :func:`planned` promised before
    any is drawn: no file listed (a results folder names only files it holds), ``drawing`` what
    is to come, in words (stopped there, the run's ``--resume`` draws them)."""
    if not info.get("files"):
        return dict(info)
    return {"files": [], "skipped": None, "drawing": [WHAT[f] for f in info["files"]]}


def draw(out, model, result, info: dict, log=print, on_file=None) -> dict:
    """Write what :func:`planned` promised into the folder ``out``: the picture (the converged
    state in the four views) and the animation (one frame per state). Returns ``info`` as it
    turned out: never raises for VTK's failures, which are said in one line and recorded as
    ``skipped`` with only the files written in ``files``. ``on_file(info so far)`` is called
    after each file is written (listing it, and ``drawing`` the ones still to come)."""
    out = Path(out)
    if not info.get("files"):
        return info
    done = {"files": [], "skipped": None}

    def written(name):
        done["files"].append(name)
        if on_file is not None:
            rest = [f for f in info["files"] if f not in done["files"]]
            on_file({**done, **({"drawing": [WHAT[f] for f in rest]} if rest else {})})

    try:
        render_result(model, result, -1, path=out / PICTURE, antialias=False)  # multisampling: 2x the time
        written(PICTURE)
        animation(model, result, out / ANIMATION)
        done["animation_frames"] = len(result.bar_sections)
        written(ANIMATION)
    except Exception as exc:  # VTK fails in many ways; the run's results are already saved
        done["skipped"] = f"{type(exc).__name__}: {exc}".splitlines()[0][:200]
        log(f"3D rendering failed, the other results are complete: {done['skipped']}")
    return done


def run_outputs(out, model, result, log=print) -> dict:
    """Write the run's 3D picture (:data:`PICTURE`, the converged state in the four views)
    and animation (:data:`ANIMATION`) into the folder ``out``: :func:`planned`, then
    :func:`draw`. Never raises for want of OpenGL: it says why in one line and returns
    ``{"files": [], "skipped": reason}``. Nothing here depends on the machine's speed (times
    are in ``benchmarks/output_cost.py``), so summaries of the same run compare equal."""
    return draw(out, model, result, planned(result, log=log), log=log)


def results_md(info: dict | None) -> str:
    """The lines of ``results.md`` that list the 3D files (or say why there are none)."""
    if not info:
        return ""
    lines = ["## The femur in 3D", ""]
    if PICTURE in info.get("files", []):
        lines.append(f"- `{PICTURE}`: the converged proximal femur, anterior, medial, coronal cut-away and "
                     "head from above (bars by radius, cortex by thickness, loads as arrows)")
    if ANIMATION in info.get("files", []):
        lines.append(f"- `{ANIMATION}`: the coronal cut-away at every iteration, "
                     f"{info.get('animation_frames', 0)} frames")
    if info.get("drawing"):
        lines.append(f"- still being drawn when this file was written: {' and '.join(info['drawing'])} (if the run "
                     "was stopped there, `femurbook run --resume` on this folder draws them)")
    if info.get("skipped"):
        lines.append(f"- no 3D files: {info['skipped']}")
    return "\n".join(lines) + "\n"
