"""Pictures of the femur in 3D: a state in several views side by side, and the animation of a run.

* :func:`render`, :func:`render_result` -- one state (section indices) in ``views``, as an
  image array and optionally a PNG;
* :func:`groups` -- the trabecular groups: a coronal slab of the thick bars, tension and
  compression in two colours (the 3D counterpart of the paper's Figure 6);
* :func:`animation` -- an animated GIF, one frame per saved state of an adaptation;
* :func:`loads_of` -- the load groups of a femur model, to draw as arrows;
* :func:`write_png`, :func:`write_gif`, :func:`png_bytes` -- the image files.

The drawing itself is a :class:`~femurbook.results.scene.Scene` (off screen, PyVista).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import FemurbookError
from ..io import atomic_write
from .scene import VIEW_TITLES, Scene


def loads_of(model) -> dict | None:
    """{name: (node ids, force per node)} of a femur model (``load_groups`` with the forces
    of ``load_nodes`` / ``load_forces``), or None."""
    groups = getattr(model, "load_groups", None) or {}
    ln, lf = getattr(model, "load_nodes", None), getattr(model, "load_forces", None)
    if ln is None or lf is None or not len(ln):
        return None
    ln, lf = np.asarray(ln), np.asarray(lf, float)
    out = {}
    for name, ids in groups.items():
        ids = np.atleast_1d(np.asarray(ids))
        if not len(ids) or name.startswith("_"):
            continue
        rows = np.flatnonzero(np.isin(ln, ids))
        if len(rows):
            out[name] = (ln[rows], lf[rows])
    return out or {"loads": (ln, lf)}


def render(nodes, bars, bar_sections, shells=None, shell_sections=None, landmarks=None, *,
           views=("anterior", "medial", "coronal", "head"), path=None, panel=(480, 600), **scene_kw) -> np.ndarray:
    """The state given by its section indices, seen in ``views`` side by side; returns the
    image (height, width, 3) and writes it to ``path`` (PNG) if given. ``scene_kw`` go to
    :class:`Scene` (region, cut, width, loads, fixed, minimum, params, ...); the text is sized
    for the whole picture shown ``shown_width`` px wide (:func:`~femurbook.results.scene.font_size`)."""
    images = []
    titles = scene_kw.pop("titles", None)
    scene_kw.setdefault("picture_width", len(views) * panel[0])
    scene_kw.setdefault("text_lines", 1)
    # a window per view: drawing the views one after another in one cleared window measured
    # slower (benchmarks/results/output_cost.txt)
    for i, view in enumerate(views):
        title = titles[i] if titles else VIEW_TITLES[view]
        with Scene(nodes, bars, shells, landmarks, view=view, window_size=panel, title=title,
                   scalar_bars=(i == len(views) - 1), **scene_kw) as sc:
            images.append(sc.set_state(bar_sections, shell_sections).image())
    img = np.concatenate(images, axis=1)
    if path is not None:
        write_png(path, img)
    return img


def write_png(path, img) -> Path:
    """Write an image array as PNG, atomically."""
    from PIL import Image

    image = Image.fromarray(np.ascontiguousarray(img, np.uint8))
    return atomic_write(path, lambda tmp: image.save(tmp, format="PNG"))


def render_result(model, result, state=-1, path=None, **kw) -> np.ndarray:
    """:func:`render` of state ``state`` of an ``AdaptationResult`` on its femur ``model``
    (anything with nodes, bars, shells, landmarks; loads and supports drawn when it has them)."""
    kw.setdefault("loads", loads_of(model))
    kw.setdefault("fixed", getattr(model, "fixed", None))
    return render(model.nodes, model.bars, result.bar_sections[state], model.shells, result.shell_sections[state],
                  getattr(model, "landmarks", {}), path=path, params=result.params, **kw)


#: :func:`groups`: the slab's thickness (mm) and the thinnest bar drawn (mm) by default.
GROUPS_SLAB = 8.0
GROUPS_MIN_RADIUS = 0.25


def groups(model, result, state=-1, path=None, *, width=GROUPS_SLAB, min_radius=GROUPS_MIN_RADIUS,
           window_size=(900, 900), **scene_kw) -> np.ndarray:
    """The trabecular groups of the proximal femur: bars at least ``min_radius`` mm thick in a
    coronal slab ``width`` mm thick through the head centre, seen from the front, in tension and
    in compression in two colours; the cortex of the slab grey. ``result.bar_strain`` gives the
    signs (the last state's), so only ``state=-1`` is drawn. Returns the image; writes a PNG to
    ``path`` if given."""
    if state != -1:
        raise FemurbookError("groups() draws the last state only: the result keeps the strains of that state")
    scene_kw.setdefault("loads", loads_of(model))
    scene_kw.setdefault("fixed", getattr(model, "fixed", None))
    scene_kw.setdefault("title", "trabecular groups: a %g mm coronal slab, bars of r >= %g mm" % (width, min_radius))
    scene_kw.setdefault("text_lines", 1)
    with Scene(model.nodes, model.bars, model.shells, getattr(model, "landmarks", {}), view="coronal", cut="slab",
               width=width, colour="sign", min_radius=min_radius, window_size=window_size, params=result.params,
               **scene_kw) as sc:
        img = sc.set_state(result.bar_sections[-1], result.shell_sections[-1], bar_strain=result.bar_strain).image()
    if path is not None:
        write_png(path, img)
    return img


def animation(model, result, path, *, view="coronal", states=None, window_size=(480, 560), fps=6.0,
              hold: float = 1.5, progress=None, **scene_kw) -> Path:
    """An animated GIF of the adaptation: one frame per saved state of ``result`` (all by
    default), the last held for ``hold`` s. Returns the path."""
    if not str(path).lower().endswith(".gif"):
        raise FemurbookError(f"the animation is written as GIF; give a .gif path, not {path}")
    states = range(len(result.bar_sections)) if states is None else states
    eff = result.history.get("effective_bars") if isinstance(result.history, dict) else None
    frames = []
    scene_kw.setdefault("loads", loads_of(model))
    scene_kw.setdefault("antialias", False)
    with Scene(model.nodes, model.bars, model.shells, getattr(model, "landmarks", {}), view=view,
               window_size=window_size, params=result.params, **scene_kw) as sc:
        for i in states:
            text = f"iteration {i}" if i else "base model: all bars thinnest"
            if eff is not None and i < len(eff):
                text += f"\n{int(eff[i]):,} effective bars"
            frames.append(sc.set_state(result.bar_sections[i], result.shell_sections[i], text=text).image())
            if progress:
                progress(i)
    durations = [1000.0 / fps] * len(frames)
    durations[-1] = 1000.0 * hold
    return atomic_write(path, lambda tmp: write_gif(tmp, frames, durations))


def write_gif(path, frames, durations_ms) -> None:
    """Frames (h, w, 3) uint8 as a looping GIF: one 255-colour palette for all of them, taken
    from the first and the last frame (a palette per frame would be slower and larger)."""
    from PIL import Image

    ref = Image.fromarray(np.concatenate([frames[0], frames[-1]], axis=0)).quantize(
        colors=255, method=Image.Quantize.FASTOCTREE)
    pal = [Image.fromarray(np.ascontiguousarray(f)).quantize(palette=ref, dither=Image.Dither.NONE) for f in frames]
    pal[0].save(path, format="GIF", save_all=True, append_images=pal[1:], duration=list(durations_ms), loop=0,
                optimize=False)


def png_bytes(img) -> bytes:
    """An image array as PNG bytes (for an ``ipywidgets.Image`` or ``IPython.display.Image``)."""
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(img, np.uint8)).save(buf, format="PNG")
    return buf.getvalue()
