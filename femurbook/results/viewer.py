"""Turning the femur round in JupyterLab: PyVista's trame back-end where it is installed, or
a :class:`Viewer` of ipywidgets sliders over off-screen pictures (which the test run uses)."""
from __future__ import annotations

import os

from ..errors import FemurbookError
from .render import png_bytes
from .scene import VIEWS, Scene


def _front_end_backend() -> str:
    """'trame' when PyVista's Jupyter back-end is installed and a reader (not the test run)
    is at the notebook; otherwise 'widget'."""
    if os.environ.get("FEMURBOOK_CI") == "1":
        return "widget"
    try:
        import trame  # noqa: F401
        import trame_vtk  # noqa: F401
    except ImportError:
        return "widget"
    return "trame"


class Viewer:
    """A view the reader can turn round: sliders for turn (azimuth) and tilt (elevation),
    a choice of view (which brings its own cut) and of cut, each change rendered off screen
    into an ``ipywidgets.Image``.
    It needs nothing but ipywidgets, so it also runs (with its defaults) in the test run."""

    def __init__(self, nodes, bars, bar_sections, shells=None, shell_sections=None, landmarks=None, *,
                 view="coronal", cut="default", window_size=(520, 600), **scene_kw):
        import ipywidgets as w

        self._args = (nodes, bars, shells, landmarks)
        self._state = (bar_sections, shell_sections)
        self._kw = dict(scene_kw, window_size=window_size)
        self.scene = None
        self.image = w.Image(format="png")
        self.view = w.Dropdown(options=list(VIEWS), value=view, description="view",
                              style={"description_width": "initial"})
        self.cut = w.Dropdown(options=[("as the view", "default"), ("none", None), ("coronal half", "coronal"),
                                       ("coronal slab", "slab")], value=cut, description="cut",
                             style={"description_width": "initial"})
        self.turn = w.IntSlider(0, min=-180, max=180, step=10, description="turn (°)",
                                 style={"description_width": "initial"})
        self.tilt = w.IntSlider(0, min=-80, max=80, step=10, description="tilt (°)",
                                 style={"description_width": "initial"})
        self.view.observe(self._view_changed, "value")
        self.cut.observe(self._rebuild, "value")
        self.turn.observe(self._redraw, "value")
        self.tilt.observe(self._redraw, "value")
        self.widget = w.HBox([self.image, w.VBox([self.view, self.cut, self.turn, self.tilt])])
        self._rebuild()

    def _view_changed(self, *_):
        """A view is a camera and its own cut (the coronal view is the anterior camera on the
        coronal cut-away): a cut chosen for the last view gives way to the new view's."""
        if self.cut.value != "default":
            self.cut.value = "default"   # observed: rebuilds the scene
        else:
            self._rebuild()

    def _rebuild(self, *_):
        if self.scene is not None:
            self.scene.close()
        nodes, bars, shells, lm = self._args
        self.scene = Scene(nodes, bars, shells, lm, view=self.view.value, cut=self.cut.value, **self._kw)
        self.scene.set_state(*self._state)
        self._redraw()

    def _redraw(self, *_):
        sc = self.scene
        sc.frame()
        cam = sc.plotter.camera
        cam.Azimuth(float(self.turn.value))
        cam.Elevation(float(self.tilt.value))
        cam.OrthogonalizeViewUp()
        self.image.value = png_bytes(sc.image())

    def _ipython_display_(self):
        from IPython.display import display

        display(self.widget)

    def close(self) -> None:
        if self.scene is not None:
            self.scene.close()


def interactive(nodes, bars, bar_sections, shells=None, shell_sections=None, landmarks=None, *,
                backend=None, view="coronal", **scene_kw):
    """An interactive 3D view of one state for JupyterLab.

    ``backend="trame"``: PyVista's Jupyter back-end (turn it with the mouse; needs
    ``pip install 'femurbook[jupyter]'``); ``"widget"``: a :class:`Viewer` (sliders, any
    Jupyter with ipywidgets). Default: trame when it is installed and a reader is at the
    notebook, the widget otherwise (and always under the test run, ``FEMURBOOK_CI=1``).
    """
    backend = backend or _front_end_backend()
    if backend == "widget":
        return Viewer(nodes, bars, bar_sections, shells, shell_sections, landmarks, view=view, **scene_kw)
    if backend != "trame":
        raise FemurbookError(f"backend must be 'trame' or 'widget', got {backend!r}")
    sc = Scene(nodes, bars, shells, landmarks, view=view, **scene_kw)
    sc.set_state(bar_sections, shell_sections)
    return sc.plotter.show(jupyter_backend="trame", return_viewer=True)
