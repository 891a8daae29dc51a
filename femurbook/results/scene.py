"""The femur in 3D: a :class:`Scene` of the bars and the cortex, drawn off screen with PyVista (VTK).

Bars are drawn as tubes of their own radius (mm), coloured by it; removed (near-zero)
bars are hidden and bars at the minimum section are drawn as faint lines, or hidden,
or as tubes (``minimum="faint" | "hide" | "tube"``; hidden by default: at paper scale
they outnumber the others and veil the architecture). The cortex is a surface coloured
by shell thickness (mm). A ``cut`` opens the femur so the inside shows: ``"coronal"``
keeps the posterior half behind the frontal plane through the head centre and the shaft
axis (the plane of the paper's Figure 5), ``"slab"`` a slab of that plane ``width`` mm
thick; ``region="proximal"`` keeps the proximal femur only. Loads are arrows ending at
their nodes, supports small grey spheres.

Femur frame (mm): x medial, y anterior, z proximal, origin at the head centre. Views:
``anterior`` (from the front), ``medial`` (from the inside of the leg), ``coronal``
(the coronal cut-away from the front), ``head`` (the head from above).

Whether OpenGL is there is :mod:`femurbook.results.opengl`'s business; pictures, the
animation and the JupyterLab viewer built on a scene are in :mod:`~femurbook.results.render`
and :mod:`~femurbook.results.viewer`.
"""
from __future__ import annotations

import numpy as np

from ..errors import FemurbookError
from ..fe.geometry import bar_vectors
from ..method.mechanostat import PAPER, AdaptationParameters, effective_sections
from .opengl import pyvista
from .regions import proximal_box  # noqa: F401 (public here: chapter 4 draws it)

#: Camera of each view: (direction from the focal point to the camera, view-up), femur frame.
VIEWS = {
    "anterior": ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
    "medial": ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
    "coronal": ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
    "head": ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0)),
}
VIEW_TITLES = {"anterior": "anterior", "medial": "medial", "coronal": "coronal cut-away",
               "head": "head from above"}
#: Default cut of each view (see :class:`Scene`).
VIEW_CUTS = {"anterior": None, "medial": None, "coronal": "coronal", "head": None}
BACKGROUND = (255, 255, 255)
#: Dark means thick for bars and cortex alike (one meaning per colour).
BAR_CMAP = "inferno_r"
CORTEX_CMAP = "viridis_r"
LOAD_COLOUR = "#222222"
#: ``colour="sign"``: bars in tension and in compression (the paper's Figure 6 colours them by
#: sign too), the cortex in one neutral grey.
TENSION_COLOUR = "#c0392b"
COMPRESSION_COLOUR = "#2166ac"
NEUTRAL_CORTEX = "#c8c8c8"
#: ``colour="sign"``: a strain within this of zero (strain) has no sign and is drawn in neither group.
SIGN_TIE = 1e-9
SUPPORT_COLOUR = "#555555"
FAINT_COLOUR = "#d4d4d4"
TEXT_BAND = 50  # px at the top of a picture kept free for its title
#: The width (px) a picture is shown at: the book's text column, about 800 px.
SHOWN_WIDTH = 800
#: Text height (px) as a reader sees it: colour-bar labels at about 9 pt (12 px), colour-bar
#: titles a little larger, a picture's title and its key in words larger still.
LABEL_TEXT, BAR_TITLE_TEXT, TITLE_TEXT = 12, 13, 16
_SCALAR_BAR = dict(color="black", n_labels=3, vertical=False)
KEY_TITLE = "cortex thickness (mm)"   # the longer colour-bar title: both bars are as wide as it


def font_size(picture_width, shown_width=SHOWN_WIDTH, shown=LABEL_TEXT) -> int:
    """The font size (px of the picture) of text that is ``shown`` px high when the picture,
    ``picture_width`` px wide, is shown ``shown_width`` px wide. A picture narrower than that is
    shown at its own size, not enlarged, so its text is ``shown`` px."""
    if not (np.isfinite(picture_width) and picture_width > 0 and np.isfinite(shown_width) and shown_width > 0):
        raise FemurbookError(f"picture and shown widths must be positive px, got {picture_width!r} and {shown_width!r}")
    return int(np.ceil(shown * max(picture_width / shown_width, 1.0)))


# ------------------------------------------------------------------ bars and cortex as PyVista meshes
def tube_frames(nodes, bars, n_sides: int = 6):
    """What a bar's tube owes to the geometry alone: its end points ``a``, ``c`` (m, 3) mm and
    the unit ring (m, ``n_sides``, 3) square to it. Computed once per scene, so a new state
    (new radii) only scales the rings (:func:`tubes_of`)."""
    X = np.asarray(nodes, float)
    b = np.asarray(bars, np.int64).reshape(-1, 2)
    a, c = X[b[:, 0]], X[b[:, 1]]
    d, length = bar_vectors(X, b)
    d /= np.maximum(length, 1e-12)[:, None]
    helper = np.where(np.abs(d[:, :1]) < 0.9, [[1.0, 0, 0]], [[0.0, 1.0, 0]])
    u = np.cross(d, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(d, u)
    th = 2 * np.pi * np.arange(n_sides) / n_sides
    ring = np.cos(th)[None, :, None] * u[:, None, :] + np.sin(th)[None, :, None] * v[:, None, :]  # (m, s, 3)
    return a, c, ring


def tubes_of(a, c, ring, radius):
    """Tubes from :func:`tube_frames` (of the bars to show) and their radii (mm): see :func:`tubes`."""
    pv = pyvista()
    r = np.asarray(radius, float).reshape(-1)
    m, n_sides = ring.shape[:2]
    if m == 0:
        empty = pv.PolyData()
        empty.cell_data["radius_mm"] = np.zeros(0)
        return empty
    pts = np.concatenate([a[:, None, :] + r[:, None, None] * ring, c[:, None, :] + r[:, None, None] * ring], axis=1)
    normals = np.concatenate([ring, ring], axis=1)
    base = (2 * n_sides * np.arange(m))[:, None]
    j = np.arange(n_sides)[None, :]
    k = (j + 1) % n_sides
    quads = np.stack([base + j, base + k, base + n_sides + k, base + n_sides + j], axis=2).reshape(-1, 4)
    faces = np.hstack([np.full((len(quads), 1), 4), quads]).ravel()
    mesh = pv.PolyData(pts.reshape(-1, 3), faces)
    mesh.point_data["Normals"] = normals.reshape(-1, 3)
    mesh.point_data.active_normals_name = "Normals"
    mesh.cell_data["radius_mm"] = np.repeat(r, n_sides)
    return mesh


def tubes(nodes, bars, radius, n_sides: int = 6):
    """Bars as closed-side prisms of their own radius: a ``pyvista.PolyData`` with point
    normals (smooth shading) and the cell array ``radius_mm`` (one value per face)."""
    return tubes_of(*tube_frames(nodes, bars, n_sides), radius)


def lines(nodes, bars):
    """Bars as plain line segments (``pyvista.PolyData``)."""
    pv = pyvista()
    b = np.asarray(bars, np.int64).reshape(-1, 2)
    if len(b) == 0:
        return pv.PolyData()
    used, inv = np.unique(b, return_inverse=True)
    cells = np.hstack([np.full((len(b), 1), 2), inv.reshape(-1, 2)]).ravel()
    return pv.PolyData(np.asarray(nodes, float)[used], lines=cells)


def cortex(nodes, shells, thickness):
    """The shells as one triangle surface with the cell array ``thickness_mm``."""
    pv = pyvista()
    sh = np.asarray(shells, np.int64).reshape(-1, 3)
    if len(sh) == 0:
        empty = pv.PolyData()
        empty.cell_data["thickness_mm"] = np.zeros(0)
        return empty
    used, inv = np.unique(sh, return_inverse=True)
    faces = np.hstack([np.full((len(sh), 1), 3), inv.reshape(-1, 3)]).ravel()
    mesh = pv.PolyData(np.asarray(nodes, float)[used], faces)
    mesh.cell_data["thickness_mm"] = np.asarray(thickness, float).reshape(-1)
    return mesh


def cut_plane(landmarks) -> tuple[np.ndarray, np.ndarray]:
    """(point, unit normal) of the coronal plane through the head centre and the shaft axis
    (:func:`femurbook.results.plots.proximal_plane_normal`); the normal points anteriorly."""
    from .plots import proximal_plane_normal

    lm = landmarks or {}
    return np.asarray(lm.get("head_centre", np.zeros(3)), float), proximal_plane_normal(lm)


def _keep(points, landmarks, region, cut, width):
    """Mask of the given points (element centres) inside the region and the cut."""
    keep = np.ones(len(points), bool)
    if region == "proximal":
        lo, hi = proximal_box(landmarks)
        keep &= np.all((points >= lo) & (points <= hi), axis=1)
    elif region not in (None, "whole"):
        raise FemurbookError(f"region must be 'proximal' or 'whole', got {region!r}")
    if cut is not None:
        c, n = cut_plane(landmarks)
        s = (points - c) @ n
        if cut == "coronal":
            keep &= s <= 0.0
        elif cut == "slab":
            keep &= np.abs(s) <= 0.5 * width
        else:
            raise FemurbookError(f"cut must be None, 'coronal' or 'slab', got {cut!r}")
    return keep


def set_camera(plotter, view, bounds, text_band: int = TEXT_BAND, key_band: int = 0):
    """Parallel projection along the view, framing ``bounds`` between a band of ``text_band``
    px at the top of the window that is kept for the title and one of ``key_band`` px at the
    bottom kept for the colour bars."""
    if view not in VIEWS:
        raise FemurbookError(f"unknown view {view!r}; the views are {', '.join(VIEWS)}")
    direction, up = (np.asarray(x, float) for x in VIEWS[view])
    lo, hi = np.asarray(bounds[::2], float), np.asarray(bounds[1::2], float)
    right = np.cross(-direction, up)
    extent_up = 0.5 * float(np.abs(up) @ (hi - lo))
    extent_right = 0.5 * float(np.abs(right) @ (hi - lo))
    w, h = plotter.window_size
    band = min(text_band / max(h, 1), 0.3)         # fraction of the height kept for the title
    low = min(key_band / max(h, 1), 0.35)          # ... and for the colour bars
    scale = 1.05 * max(extent_up / (1.0 - band - low), extent_right * h / max(w, 1))  # half the height seen, mm
    focal = 0.5 * (lo + hi) + (band - low) * scale * up    # the object sits between the bands
    size = float(np.linalg.norm(hi - lo))
    plotter.camera_position = [tuple(focal + 2.5 * size * direction), tuple(focal), tuple(up)]
    plotter.camera.parallel_projection = True
    plotter.camera.parallel_scale = scale


class Scene:
    """A femur model prepared for drawing: what is cut away and what is shown is fixed
    here, so the states of a run are drawn one after another cheaply (:meth:`set_state`,
    then :meth:`image`); the off-screen window and its actors are kept and only their data
    change.

    nodes (n, 3) mm; bars (m, 2); shells (k, 3); landmarks: the model's (head centre,
    head radius, shaft axis, greater trochanter); ``view``: one of :data:`VIEWS`; ``cut``:
    None, "coronal" or "slab" (``width`` mm), "default" = the view's own
    (:data:`VIEW_CUTS`); ``region``: "proximal" or "whole"; ``loads``: {name: (node ids,
    force per node (3,) or (p, 3) N)} or None; ``fixed``: node ids of the supports or None;
    ``minimum``: "hide", "faint" or "tube" for bars at the minimum section; ``window_size``:
    (width, height) px; ``antialias``: 4x multisampling (slower in software OpenGL).
    Text is sized for the reader: the scene is a panel of a picture ``picture_width`` px wide
    (default: its own width) shown ``shown_width`` px wide (default :data:`SHOWN_WIDTH`), and
    its colour-bar labels are then :data:`LABEL_TEXT` px high as shown (:func:`font_size`);
    the top band keeps room for ``text_lines`` lines of title and state text.
    ``colour``: "radius" (bars coloured by radius, the cortex by thickness) or "sign" (bars in
    tension and in compression in two colours, the cortex grey: :meth:`set_state` then needs
    ``bar_strain``); ``min_radius`` (mm): only bars at least this thick are drawn.
    """

    def __init__(self, nodes, bars, shells=None, landmarks=None, *, view="anterior", cut="default",
                 region="proximal", width=5.0, loads=None, fixed=None, params: AdaptationParameters = PAPER,
                 minimum="hide", window_size=(600, 720), cortex_opacity=1.0, scalar_bars=True, title=None,
                 antialias=True, colour="radius", min_radius=None, picture_width=None, shown_width=SHOWN_WIDTH,
                 text_lines=2):
        self.pv = pyvista()
        if view not in VIEWS:
            raise FemurbookError(f"unknown view {view!r}; the views are {', '.join(VIEWS)}")
        if minimum not in ("faint", "hide", "tube"):
            raise FemurbookError(f"minimum must be 'faint', 'hide' or 'tube', got {minimum!r}")
        if colour not in ("radius", "sign"):
            raise FemurbookError(f"colour must be 'radius' or 'sign', got {colour!r}")
        if min_radius is not None and not (np.isfinite(min_radius) and min_radius >= 0):
            raise FemurbookError(f"min_radius must be a radius in mm (>= 0) or None, got {min_radius!r}")
        self.colour, self.min_radius = colour, min_radius
        self.nodes = np.asarray(nodes, float)
        if self.nodes.ndim != 2 or self.nodes.shape[1] != 3:
            raise FemurbookError(f"nodes must be an (n, 3) array of coordinates in mm, got shape {self.nodes.shape}")
        self.bars = np.asarray(bars, np.int64).reshape(-1, 2)
        self.shells = np.zeros((0, 3), np.int64) if shells is None else np.asarray(shells, np.int64).reshape(-1, 3)
        for name, conn in (("bars", self.bars), ("shells", self.shells)):
            if conn.size and (conn.min() < 0 or conn.max() >= len(self.nodes)):
                raise FemurbookError(f"{name} refer to node {int(conn.max())}, but there are {len(self.nodes)} nodes")
        self.landmarks = landmarks or {}
        self.view, self.params, self.minimum = view, params, minimum
        self.cut = VIEW_CUTS[view] if cut == "default" else cut
        X = self.nodes
        self.bar_sel = np.flatnonzero(_keep(0.5 * (X[self.bars[:, 0]] + X[self.bars[:, 1]]) if len(self.bars)
                                            else np.zeros((0, 3)), self.landmarks, region, self.cut, width))
        self.shell_sel = np.flatnonzero(_keep(X[self.shells].mean(axis=1) if len(self.shells) else np.zeros((0, 3)),
                                              self.landmarks, region, self.cut, width))
        self.cortex_opacity, self.scalar_bars, self.title = cortex_opacity, scalar_bars, title
        self._frames = tube_frames(X, self.bars[self.bar_sel])  # the selected bars' tube geometry, kept
        self._cortex = None  # the cortex mesh of the selected shells, built at the first state
        theme = self.pv.themes.Theme()
        theme.allow_empty_mesh = True
        theme.multi_samples = 4 if antialias else 0
        p = self.pv.Plotter(off_screen=True, window_size=tuple(int(v) for v in window_size), theme=theme)
        wide = window_size[0] if picture_width is None else picture_width
        self.fonts = {k: font_size(wide, shown_width, px) for k, px in
                      (("label", LABEL_TEXT), ("bar_title", BAR_TITLE_TEXT), ("title", TITLE_TEXT))}
        p.set_background("white")
        self.plotter = p
        self._actors, self._meshes = {}, {}
        self.rmax = params.bar_radius.maximum
        self.tmax = params.shell_thickness.maximum
        # the view frames the region (not the state), so every state is drawn at the same scale
        if region == "proximal":
            lo, hi = proximal_box(self.landmarks)
            used = np.unique(np.concatenate([self.bars[self.bar_sel].ravel(), self.shells[self.shell_sel].ravel()]))
            pts = X[used] if len(used) else X
            lo, hi = np.maximum(lo, pts.min(axis=0)), np.minimum(hi, pts.max(axis=0))
        else:
            lo, hi = X.min(axis=0), X.max(axis=0)
        self.bounds = (lo[0], hi[0], lo[1], hi[1], lo[2], hi[2])
        self._static(loads, fixed)
        self.text_band = int(np.ceil(max(text_lines, 1) * 1.25 * self.fonts["title"])) + 10
        self.frame()

    def frame(self) -> "Scene":
        """Point the camera along the view, the region between the title and the colour bars."""
        set_camera(self.plotter, self.view, self.bounds, text_band=self.text_band, key_band=self._key_band())
        return self

    def _key_height(self) -> float:
        """Height (px) of one colour bar: its title, the bar and its labels."""
        return 1.4 * self.fonts["bar_title"] + self.fonts["label"] + 1.4 * self.fonts["label"]

    def _key_band(self) -> int:
        """Height (px) at the bottom of the picture kept for the colour bars or the key in words."""
        if not self.scalar_bars:
            return 0
        if self.colour == "sign":
            return int(np.ceil(3 * 1.25 * self.fonts["title"])) + 12
        keys = 1 + (len(self.shells) > 0)
        return int(np.ceil(keys * (self._key_height() + 6))) + 8

    def _labels_below(self):
        """Colour-bar labels under the bar, the title above it (VTK puts both above by default)."""
        for bar in self.plotter.scalar_bars.values():
            bar.SetTextPositionToPrecedeScalarBar()

    def _bar_args(self, title, fmt, slot) -> dict:
        """The scalar_bar_args of colour bar number ``slot`` from the bottom, sized for the reader."""
        w, h = self.plotter.window_size
        left = (1.2 * self.fonts["label"] + 6) / w             # half a label "0.0" fits left of the bar
        width = min(0.96 - 2 * left, max(0.42, 0.62 * self.fonts["bar_title"] * len(KEY_TITLE) / w))
        return dict(_SCALAR_BAR, title=title, fmt=fmt, width=width, height=self._key_height() / h, position_x=left,
                    position_y=(8 + slot * (self._key_height() + 6)) / h,
                    title_font_size=self.fonts["bar_title"], label_font_size=self.fonts["label"])

    def _static(self, loads, fixed):
        pv, p = self.pv, self.plotter
        lo, hi = np.asarray(self.bounds[::2]), np.asarray(self.bounds[1::2])
        size = float(np.linalg.norm(hi - lo))
        if loads:
            groups = []
            for name, (ids, force) in loads.items():
                ids = np.atleast_1d(np.asarray(ids, np.int64))
                f = np.broadcast_to(np.asarray(force, float), (len(ids), 3)).sum(axis=0)
                groups.append((self.nodes[ids].mean(axis=0), f))
            fmax = max(np.linalg.norm(f) for _, f in groups) or 1.0
            starts = []
            for at, f in groups:
                inside = np.all((at >= lo - 1e-9) & (at <= hi + 1e-9))
                if not inside or np.linalg.norm(f) == 0:
                    continue
                length = 0.22 * size * np.linalg.norm(f) / fmax
                direction = f / np.linalg.norm(f)
                arrow = pv.Arrow(start=at - length * direction, direction=direction, scale=length,
                                 tip_length=0.25, tip_radius=0.07, shaft_radius=0.025)
                p.add_mesh(arrow, color=LOAD_COLOUR, render=False, reset_camera=False)
                starts.append(at - length * direction)
            if starts:  # frame the arrows too
                s = np.array(starts)
                lo, hi = np.minimum(lo, s.min(axis=0)), np.maximum(hi, s.max(axis=0))
                self.bounds = (lo[0], hi[0], lo[1], hi[1], lo[2], hi[2])
        if fixed is not None and len(np.atleast_1d(fixed)):
            pts = self.nodes[np.atleast_1d(np.asarray(fixed, np.int64))]
            pts = pts[np.all((pts >= lo - 1e-9) & (pts <= hi + 1e-9), axis=1)]
            if len(pts):
                p.add_mesh(pv.PolyData(pts), color=SUPPORT_COLOUR, point_size=6.0, render_points_as_spheres=True,
                           render=False, reset_camera=False)

    def _show(self, key, mesh, **kw):
        """Put ``mesh`` on the screen under ``key``: the first time as a new actor, then by
        swapping the data of the same actor (a new actor costs a shader build per render)."""
        if key in self._meshes:
            self._meshes[key].shallow_copy(mesh)
            self._meshes[key].Modified()
        else:
            held = self.pv.PolyData()
            held.shallow_copy(mesh)
            self._meshes[key] = held
            self._actors[key] = self.plotter.add_mesh(held, render=False, reset_camera=False, **kw)

    def set_state(self, bar_sections, shell_sections=None, text=None, bar_strain=None) -> "Scene":
        """Show one state: bar and shell section indices (as ``AdaptationResult`` keeps them;
        ``shell_sections`` None: every shell at the minimum thickness); ``bar_strain`` (m,)
        strain of every bar, for ``colour="sign"``."""
        pv = self.pv
        bs = np.asarray(bar_sections).reshape(-1)
        if bs.shape != (len(self.bars),):
            raise FemurbookError(f"bar_sections has {bs.size} entries for {len(self.bars)} bars")
        sel = self.bar_sel
        s = bs[sel]
        show = (s > 0) if self.minimum != "tube" else effective_sections(s)
        if self.min_radius is not None:
            show &= self.params.bar_radius.size_of(s) >= self.min_radius
        if self.colour == "sign":
            return self._set_signed(bs, show, shell_sections, text, bar_strain)
        big = sel[show]
        small = sel[s == 0] if self.minimum == "faint" else sel[:0]
        self.shown = {"tubes": len(big), "faint": len(small)}
        self._show("faint", lines(self.nodes, self.bars[small]) if len(small) else pv.PolyData(),
                   color=FAINT_COLOUR, line_width=1.0, lighting=False)
        sb = self._bar_args("bar radius (mm)", "%.1f", slot=int(len(self.shells) > 0))
        a, c, ring = self._frames
        self._show("bars", tubes_of(a[show], c[show], ring[show], self.params.bar_radius.size_of(bs[big])),
                   scalars="radius_mm", cmap=BAR_CMAP, clim=(0.0, self.rmax),
                   smooth_shading=True, show_scalar_bar=self.scalar_bars, scalar_bar_args=sb)
        if len(self.shells):
            ts = np.zeros(len(self.shells), np.int64) if shell_sections is None else np.asarray(shell_sections)
            if ts.reshape(-1).shape != (len(self.shells),):
                raise FemurbookError(f"shell_sections has {ts.size} entries for {len(self.shells)} shells")
            t = self.params.shell_thickness.size_of(ts.reshape(-1)[self.shell_sel])
            if self._cortex is None:  # the surface is built once; a new state only re-colours it
                self._cortex = cortex(self.nodes, self.shells[self.shell_sel], t)
                sc = self._bar_args(KEY_TITLE, "%.0f", slot=0)
                self._actors["cortex"] = self.plotter.add_mesh(
                    self._cortex, render=False, reset_camera=False, scalars="thickness_mm", cmap=CORTEX_CMAP,
                    clim=(0.0, self.tmax), opacity=self.cortex_opacity, show_scalar_bar=self.scalar_bars,
                    scalar_bar_args=sc)
            elif len(t):
                self._cortex.cell_data["thickness_mm"][:] = t
                self._cortex.Modified()
        self._labels_below()
        return self._label(text)

    def _label(self, text) -> "Scene":
        """The title and the state's ``text`` at the top of the picture."""
        label = "\n".join(x for x in (self.title, text) if x)
        if "text" in self._actors:
            self._actors["text"].SetInput(label)
        elif label:
            self._actors["text"] = self._text(label, top=True)
        return self

    def _text(self, text, top: bool):
        """Black text of the title size at the top left (its first line at the top) or the bottom left."""
        actor = self.pv.Text(text)
        actor.prop.font_size = self.fonts["title"]
        actor.prop.color = "black"
        actor.prop.justification_vertical = "top" if top else "bottom"
        actor.position = (8, self.plotter.window_size[1] - 6) if top else (8, 6)
        self.plotter.add_actor(actor, reset_camera=False, pickable=False, render=False)
        return actor

    def _set_signed(self, bs, show, shell_sections, text, bar_strain) -> "Scene":
        """:meth:`set_state` for ``colour="sign"``: tension and compression as two tube sets."""
        if bar_strain is None:
            raise FemurbookError("colour='sign' needs the bars' strains: set_state(..., bar_strain=result.bar_strain)")
        eps = np.asarray(bar_strain, float).reshape(-1)
        if eps.shape != (len(self.bars),):
            raise FemurbookError(f"bar_strain has {eps.size} entries for {len(self.bars)} bars")
        e = eps[self.bar_sel]
        a, c, ring = self._frames
        self.shown = {}
        for key, colour, side in (("tension", TENSION_COLOUR, e > SIGN_TIE),
                                  ("compression", COMPRESSION_COLOUR, e < -SIGN_TIE)):
            pick = show & side
            self.shown[key] = int(pick.sum())
            r = self.params.bar_radius.size_of(bs[self.bar_sel[pick]])
            self._show(key, tubes_of(a[pick], c[pick], ring[pick], r), color=colour, smooth_shading=True)
        if len(self.shells) and "cortex" not in self._actors:
            self._cortex = cortex(self.nodes, self.shells[self.shell_sel], np.zeros(len(self.shell_sel)))
            self._actors["cortex"] = self.plotter.add_mesh(self._cortex, render=False, reset_camera=False,
                                                           color=NEUTRAL_CORTEX, opacity=self.cortex_opacity)
        if self.scalar_bars and "legend" not in self._actors:   # a key in words, in black, at the bottom left
            self._actors["legend"] = self._text("red: bars in tension\nblue: bars in compression\ngrey: cortex",
                                                top=False)
        return self._label(text)

    def image(self) -> np.ndarray:
        """The picture as an (height, width, 3) uint8 array."""
        self.plotter.renderer.ResetCameraClippingRange()  # the near plane must not cut what is drawn now
        self.plotter.render()
        img = self.plotter.screenshot(return_img=True)
        return np.ascontiguousarray(img[..., :3])

    def close(self) -> None:
        self.plotter.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
