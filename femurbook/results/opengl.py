"""Can 3D pictures be rendered here? Off-screen OpenGL, probed once, explained in one line.

Rendering needs an OpenGL context but never a display: on Linux VTK's wheel renders through
EGL or OSMesa (Debian packages ``libegl1`` or ``libosmesa6``). :func:`unavailable` probes that
once, in a separate process (a machine without OpenGL can abort the process that tries), and
says why not in one line; :func:`require` raises :class:`RenderUnavailable` with that reason;
:func:`pyvista` hands out the module once rendering is known to work.

:func:`start_probe` starts that process early, so a run's other work overlaps it, and returns it
as a :class:`Probe` the caller holds (and hands to :func:`unavailable`). The module keeps only the
answer, a string or None, once it is known: a fact of the machine, not of a run.
"""
from __future__ import annotations

import os
import subprocess
import sys

from ..errors import FemurbookError


class RenderUnavailable(FemurbookError):
    """3D rendering cannot run here: PyVista is not installed or there is no OpenGL."""


PROBE = """
import pyvista as pv
p = pv.Plotter(off_screen=True, window_size=(64, 48))
p.set_background("white")
p.add_mesh(pv.Sphere(radius=0.5), color="black")
img = p.screenshot(return_img=True)
window = p.render_window.GetClassName()
p.close()
print("femurbook-render-ok", window) if (img[..., :3] < 128).any() else print("femurbook-render-blank")
"""
_ANSWER = ()  # () until probed: then the reason (str) or None, for the rest of the process


def _headless_env() -> None:
    """Without a display, ask VTK for its EGL window first (it would try X and warn)."""
    if sys.platform.startswith("linux") and not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")


def _start() -> "subprocess.Popen | str":
    """The test render, started in a fresh interpreter; or why it cannot start (one line).
    Whether PyVista is installed is asked without importing it here (a second of imports)."""
    import importlib.util

    if "pyvista" in sys.modules:
        found = sys.modules["pyvista"] is not None
    else:
        try:
            found = importlib.util.find_spec("pyvista") is not None
        except (ImportError, ValueError):
            found = False
    if not found:
        return "PyVista is not installed (no module named 'pyvista'); install it with pip install pyvista"
    _headless_env()
    try:
        return subprocess.Popen([sys.executable, "-c", PROBE], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True, env=dict(os.environ))
    except OSError as exc:
        return f"a test render could not start ({exc})"


def _probe(timeout: float = 120.0, proc=None) -> str | None:
    proc = _start() if proc is None else proc
    if isinstance(proc, str):
        return proc
    try:
        stdout, stderr = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        return f"a test render did not finish in {timeout:.0f} s"
    ok = [ln.split() for ln in stdout.splitlines() if ln.startswith("femurbook-render-ok")]
    if ok:
        if len(ok[0]) > 1 and "VTK_DEFAULT_OPENGL_WINDOW" in os.environ:
            # the window class that worked (EGL, or OSMesa where EGL is missing): asked for
            # first from now on, so VTK does not warn about the ones it tried before
            os.environ["VTK_DEFAULT_OPENGL_WINDOW"] = ok[0][1]
        return None
    if "femurbook-render-blank" in stdout:
        return "a test render came back blank (OpenGL works but draws nothing)"
    return ("no usable OpenGL for off-screen rendering (" + _why(proc.returncode, stderr)
            + "); on a Debian/Ubuntu server install libegl1 or libosmesa6")


def _why(returncode: int, stderr: str) -> str:
    """What a failed test render said: how it ended and VTK's last warning or error."""
    import re
    import signal

    if returncode < 0:
        try:
            how = f"the test render crashed with {signal.Signals(-returncode).name}"
        except ValueError:
            how = f"the test render was killed by signal {-returncode}"
    else:
        how = f"the test render exited with status {returncode}"
    text = re.sub(r"\x1b\[[0-9;]*m", "", stderr or "")
    rows = [ln for ln in text.splitlines() if ln.strip()]
    vtk = [ln.split("| ", 1)[1].strip() for ln in rows if "WARN|" in ln or "ERR|" in ln]
    last = (vtk or [ln.strip() for ln in rows] or [""])[-1]
    return how + (f": {last[:150]}" if last else "")


class Probe:
    """The test render running in its own process (a second or two: a fresh interpreter imports
    PyVista and draws), or the answer where it is known already; :meth:`reason` collects it once."""

    def __init__(self, proc=None):
        self._proc = proc

    @property
    def running(self) -> bool:
        return self._proc is not None

    def reason(self) -> str | None:
        """Why 3D rendering cannot run here, or None: the process's answer once this probe finishes."""
        global _ANSWER
        if self._proc is not None:
            proc, self._proc = self._proc, None
            _ANSWER = _probe(proc=proc)
        return unavailable()


def start_probe() -> Probe:
    """Start the test render in the background, so that other work overlaps it (nothing is started
    where the answer is known); hand the :class:`Probe` to :func:`unavailable`."""
    return Probe(None if _ANSWER != () else _start())


def unavailable(probe: Probe | None = None, refresh: bool = False) -> str | None:
    """Why 3D rendering cannot run here (one line), or None when it can. Probed once per process:
    by ``probe`` (started by :func:`start_probe`) if given, else here."""
    global _ANSWER
    if probe is not None and probe.running and not refresh:
        return probe.reason()
    if refresh or _ANSWER == ():
        _ANSWER = _probe()
    return _ANSWER


def require() -> None:
    """Raise :class:`RenderUnavailable` (saying why) unless 3D rendering can run here."""
    reason = unavailable()
    if reason:
        raise RenderUnavailable(f"3D rendering is not available: {reason}")


def pyvista():
    """The ``pyvista`` module, once :func:`require` has said rendering can run here."""
    require()
    import pyvista as pv

    return pv
