"""The graded exercises' checks: a student's answer against the package's own reference.

A chapter's grade cell is one line, ``check("1.1", globals())``. The check reads the student's
named answer from that namespace, computes the reference with the package at grading time (the
same ``Structure``, ``update_bar_radius`` and ``adapt`` the chapter teaches), and raises
:class:`AnswerError` with one sentence per failed part saying what to look at: the common
mistakes (a radius scaled like an area, a size not snapped to a section, a strain in µε, the sign
of compression, a missing support) are recognised by the number they produce. Tolerances are
relative, loose enough for any correct method on any machine (round-off is below 1e-12) and
tight enough that none of the mistakes passes.

``check(key, ns, values=False)`` only checks that the answer exists and has the right type and
shape (the visible test of the student edition); the values are the hidden test.
"""
from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Callable, Mapping

import numpy as np

from ...errors import FemurbookError, MechanismError
from ...fe.material import E_BONE
from ...fe.structure import Structure
from ...method.adaptation import adapt
from ...method.mechanostat import PAPER, Mechanostat, bar_area, update_bar_radius
from ...method.network import knn_bars

#: relative tolerance on a number a correct method computes (round-off is ~1e-12)
RTOL = 1e-6


class AnswerError(AssertionError):
    """A student's answer that fails its check; the message says what to look at."""


@dataclass(frozen=True)
class Exercise:
    """A graded exercise: its points, what the student defines, and its check."""
    key: str
    points: int
    answer: str
    names: tuple
    check: Callable


def _exercise(key, points, answer, names):
    """Mark a check function as the check of exercise ``key`` (collected into :data:`EXERCISES`)."""
    def mark(function):
        function.exercise = Exercise(key, points, answer, tuple(names), function)
        return function
    return mark


# --- reading an answer -------------------------------------------------------------------------

def _missing(key, ns, names) -> list[str]:
    """Sentences for the answer names the namespace lacks."""
    return [f"`{name}` is not defined: define it in the answer cell of exercise {key}"
            for name in names if name not in ns]


def _array(name, value, shape=None) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise AnswerError(f"`{name}` should be a number or an array of numbers, not {type(value).__name__}") from None
    if shape is not None and a.shape != shape:
        raise AnswerError(f"`{name}` should have shape {shape}, it has shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise AnswerError(f"`{name}` holds NaN or infinity: a square root of a negative strain? "
                          "(the rule uses |ε|)")
    return a


def _close(a, b, rtol=RTOL) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and bool(np.allclose(a, b, rtol=rtol, atol=rtol * np.max(np.abs(b))))


def _raise(key, problems):
    if problems:
        raise AnswerError(f"Exercise {key}: " + " ".join(p if p.endswith(("?", ".")) else p + "." for p in problems))


def check(key: str, ns: dict, values: bool = True) -> None:
    """Check exercise ``key``'s answer in namespace ``ns``; raise :class:`AnswerError` if it fails."""
    if key not in EXERCISES:
        raise FemurbookError(f"no graded exercise {key!r}: the graded ones are {', '.join(EXERCISES)}")
    ex = EXERCISES[key]
    _raise(key, _missing(key, ns, ex.names))
    problems = ex.check(ns, values)
    _raise(key, problems)
    print(f"Exercise {key}: {'all checks passed' if values else 'the answer is there, of the right form'}.")


# --- chapter 1: the three-bar truss -------------------------------------------------------------

#: the truss of section 1.3 (the problem's data: mm, rad, N, MPa, mm²)
TRUSS = dict(L=100.0, theta=np.radians(45.0), P=1000.0, E=E_BONE, A=3.0)
#: the strain target of sections 1.7 and chapter 5 (strain)
TARGET = PAPER.mechanostat.target_strain


def three_bar_truss(P=TRUSS["P"], theta=TRUSS["theta"], H=0.0, area=TRUSS["A"]) -> Structure:
    """The three-bar truss of section 1.3 (middle, left, right; node 0 the loaded node D)."""
    L, E = TRUSS["L"], TRUSS["E"]
    w = L * np.tan(theta)
    s = Structure(np.array([[0.0, 0.0, 0.0], [-w, 0.0, L], [0.0, 0.0, L], [w, 0.0, L]]))
    s.add_bars([[0, 2], [0, 1], [0, 3]], area=area, E=E)
    s.fix([1, 2, 3])
    s.fix([0], "y")
    s.add_load([0], [H, 0.0, -P])
    return s


def _check_structure(name, st, reference) -> list[str]:
    """Sentences on a student's Structure against the reference one (supports, load, solve)."""
    if not isinstance(st, Structure):
        return [f"`{name}` should be a femurbook Structure, not {type(st).__name__}"]
    if st.supports.shape != reference.supports.shape:
        return [f"`{name}` has {st.n_nodes} nodes; the truss has {reference.n_nodes}"]
    out = []
    missing = reference.supports & ~st.supports
    if missing.any():
        node, dof = np.argwhere(missing)[0]
        out.append(f"`{name}` misses a support: node {node} is not held in {'x y z rx ry rz'.split()[dof]} "
                   "(a plane truss needs its out-of-plane direction fixed, as section 1.5 does)")
    f, f_ref = st.loads[:, :3], reference.loads[:, :3]
    if _close(f, -f_ref):
        out.append(f"`{name}`'s load points up: P acts downward, along −z")
    elif _close(2 * f, f_ref):
        out.append(f"`{name}` carries P, not 2P: double the load")
    elif not _close(f, f_ref):
        out.append(f"`{name}` is not loaded by 2P downward at node 0 alone")
    if not out:
        try:
            st.solve()
        except MechanismError as err:
            out.append(f"`{name}` is a mechanism, a missing support: {err}")
    return out


@_exercise("1.1", 2, "twice (the truss under 2P, a Structure), drop_2P (mm, the drop of D, downward "
           "positive), forces_2P (N, middle, left, right bar; tension positive), A_star_2P (mm², the "
           "fully stressed area)", ("twice", "drop_2P", "forces_2P", "A_star_2P"))
def _ex_1_1(ns, values):
    P = TRUSS["P"]
    drop, forces, area = (_array("drop_2P", ns["drop_2P"], ()), _array("forces_2P", ns["forces_2P"], (3,)),
                          _array("A_star_2P", ns["A_star_2P"], ()))
    if not values:
        return [] if isinstance(ns["twice"], Structure) else ["`twice` should be a femurbook Structure"]
    reference = three_bar_truss(2 * P)
    r = reference.solve()
    drop_ref, forces_ref, area_ref = -r.displacement[0, 2], r.bar_force, 2 * P / (TRUSS["E"] * TARGET)
    out = _check_structure("twice", ns["twice"], reference)
    if _close(drop, drop_ref):
        pass
    elif _close(drop, -drop_ref):
        out.append("`drop_2P` has the wrong sign: the drop is how far D moves down, a positive number "
                   "(its z displacement is negative)")
    elif _close(drop, drop_ref / 2):
        out.append("`drop_2P` is the drop under P: the problem is linear, so the drop doubles with the load")
    elif not _close(drop, drop_ref):
        out.append("`drop_2P` is not the drop of D under 2P: read −u_z of node 0 from the solve of `twice`")
    if _close(forces, forces_ref):
        pass
    elif _close(forces, -forces_ref):
        out.append("`forces_2P` has the sign of compression: the three bars hang D from the ceiling, so "
                   "they are in tension, and tension is positive")
    elif _close(forces, forces_ref / 2):
        out.append("`forces_2P` are the forces under P: they double with the load")
    elif _close(np.sort(forces), np.sort(forces_ref)):
        out.append("`forces_2P` is in the wrong order: middle, left, right, as `bars` lists them")
    elif not _close(forces, forces_ref):
        out.append("`forces_2P` are not the bar forces under 2P: compare N1 and N2 of section 1.3")
    if _close(area, area_ref):
        pass
    elif _close(area, area_ref / 2):
        out.append("`A_star_2P` is A* under P: twice the force at the same strain needs twice the area")
    elif _close(area, area_ref / np.sqrt(2)):
        out.append("`A_star_2P` grew by √2, as the radius does: the area itself is proportional to the force")
    elif _close(area, area_ref * 1e-6):
        out.append("`A_star_2P` is a million times too small: the target strain is 1250e-6 (a strain), "
                   "not 1250 (µε)")
    elif not _close(area, area_ref):
        out.append("`A_star_2P` is not 2P/(E εt)")
    return out


def fully_stressed(theta, tol=1e-3, max_iter=500):
    """Resize the three-bar truss at ``theta`` until the middle bar is within ``tol`` of A*.

    Returns (updates, rate): the number of resizes, and the ratio of the last two errors of the
    middle bar's area, A/A* − 1 (the rate of linear convergence).
    """
    s = three_bar_truss(theta=theta)
    a, a_star, errors = np.full(3, TRUSS["A"]), TRUSS["P"] / (TRUSS["E"] * TARGET), []
    for i in range(1, max_iter + 1):
        s.set_bar_area(a)
        a = a * np.abs(s.solve().bar_strain) / TARGET
        errors.append(abs(a[0] / a_star - 1))
        if errors[-1] < tol:
            return i, errors[-1] / errors[-2]
    raise FemurbookError(f"the three-bar truss at {np.degrees(theta):.0f}° did not converge in {max_iter} updates")


@_exercise("1.2", 2, "rate_30, rate_60 (the measured rate at which the middle bar's error falls, per "
           "update, at 30° and 60°), iterations_30, iterations_60 (the updates needed to come within "
           "1e-3 of A*)", ("rate_30", "rate_60", "iterations_30", "iterations_60"))
def _ex_1_2(ns, values):
    got = {n: _array(n, ns[n], ()) for n in ("rate_30", "rate_60", "iterations_30", "iterations_60")}
    if not values:
        return []
    out = []
    for deg in (30, 60):
        theta = np.radians(deg)
        n_ref, rate_ref = fully_stressed(theta)
        rate, n = got[f"rate_{deg}"], got[f"iterations_{deg}"]
        if _close(rate, np.cos(theta), rtol=0.05):
            out.append(f"`rate_{deg}` is cos θ: the outer bars are strained cos²θ times the middle one")
        elif not _close(rate, rate_ref, rtol=0.05):
            out.append(f"`rate_{deg}` is not the measured rate: the ratio of two successive errors A/A* − 1 "
                       "near convergence, close to cos²θ")
        if abs(n - n_ref) <= 1:        # one either way: counting solves or updates
            continue
        if n in (24, 25):
            out.append(f"`iterations_{deg}` is the fixed count of section 1.7: iterate until the error is "
                       "below 1e-3, and count")
        else:
            out.append(f"`iterations_{deg}` is not the number of updates to a relative error of 1e-3: "
                       "stop on the tolerance, not on a count, and compare with ln(1e-3)/ln(cos²θ)")
    return out


@_exercise("1.3", 2, "bar_k(xa, xb, E, A) (a function: the 6 × 6 stiffness, N/mm, of the bar from xa to xb, "
           "from its strain energy)", ("bar_k",))
def _ex_1_3(ns, values):
    from ...fe.bars import bar_stiffness

    bar_k = ns["bar_k"]
    if not callable(bar_k):
        return ["`bar_k` should be a function bar_k(xa, xb, E, A)"]
    rng = np.random.default_rng(3)
    bars = [(rng.normal(size=3) * 20, rng.normal(size=3) * 20, E_BONE, float(a)) for a in (0.03, 3.0, 1.2)]
    out = []
    for xa, xb, E, A in bars:
        try:
            k = _array("bar_k(xa, xb, E, A)", bar_k(xa.copy(), xb.copy(), E, A), (6, 6))
        except AnswerError as err:
            return [str(err)]
        except Exception as exc:
            return [f"`bar_k` raised {type(exc).__name__}: {exc}"]
        if not values:
            return []
        ref, L = bar_stiffness(xa, xb, E=E, A=A), np.linalg.norm(xb - xa)
        if _close(k, ref):
            continue
        if _close(k, ref * L**2):
            out.append("`bar_k` is L² too large: n must be the unit vector (xb − xa)/L")
        elif _close(k, ref * L):
            out.append("`bar_k` is L times too large: the stiffness is EA/L, not EA")
        elif _close(np.abs(k), np.abs(ref)):
            out.append("`bar_k` has a sign wrong: the diagonal blocks are +EA/L nnᵀ, the off-diagonal ones −EA/L nnᵀ")
        else:
            out.append("`bar_k` is not the bar's stiffness: differentiate U = ½ EA/L (g·u)² twice, with "
                       "g = (−n, n)")
        break
    return out


@_exercise("1.4", 2, "areas_two_cases (mm², the three converged areas: middle, left, right)",
           ("areas_two_cases",))
def _ex_1_4(ns, values):
    got = _array("areas_two_cases", ns["areas_two_cases"], (3,))
    if not values:
        return []

    def envelope(cases):
        s = three_bar_truss()
        a = np.full(3, TRUSS["A"])
        for _ in range(500):
            s.set_bar_area(a)
            strain = np.zeros(3)
            for P, H in cases:
                s.clear_loads()
                s.add_load([0], [H, 0.0, -P])
                strain = np.maximum(strain, np.abs(s.solve().bar_strain))
            # a bar that fades is kept at 1e-12 of the largest (a zero area is refused by set_bar_area)
            a, previous = np.maximum(a * strain / TARGET, 1e-12 * a.max()), a
            if np.allclose(a, previous, rtol=1e-12):
                return a
        raise FemurbookError("the two-case resizing of the three-bar truss did not converge")

    P, H = TRUSS["P"], 500.0
    if _close(got, envelope([(P, 0.0), (0.0, H)]), rtol=1e-4):
        return []
    if _close(got, envelope([(P, H)]), rtol=1e-4):
        return ["`areas_two_cases` fits P and H applied together: they act at different times, so "
                "clear_loads() before each case and resize by the larger of the two strains"]
    if _close(got[1:], 0.0, rtol=1e-3) or got[1] < 1e-3 * got[0]:
        return ["`areas_two_cases` lets the outer bars fade: is H in the envelope?"]
    return ["`areas_two_cases` is not the fixed point of the envelope rule: resize each bar by the larger "
            "|strain| of its two cases until the areas stop changing"]


# --- chapter 5: the mechanostat -----------------------------------------------------------------

@_exercise("5.1", 2, "radius_scaled (mm, the radius after the rule, before snapping), radius_next (mm, "
           "after snapping to a section), radius_next_compression (mm, the same bar strained to −3000 µε)",
           ("radius_scaled", "radius_next", "radius_next_compression"))
def _ex_5_1(ns, values):
    names = ("radius_scaled", "radius_next", "radius_next_compression")
    scaled, nxt, comp = (_array(n, ns[n], ()) if np.ndim(ns[n]) == 0 else _array(n, ns[n], (1,))
                         for n in names)
    if not values:
        return []
    lim, factor = PAPER.bar_radius, 3000 / 1250
    start = lim.snap([0.3])[0]
    ref_next = update_bar_radius([0.3], [3000e-6], PAPER)[0]
    out = []
    if _close(scaled, 0.3 * np.sqrt(factor)) or _close(scaled, start * np.sqrt(factor)):
        pass
    elif _close(scaled, 0.3 * factor) or _close(scaled, start * factor):
        out.append("`radius_scaled` grew by ε/εt = 2.4, as the area does: the rule scales the area, so the "
                   "radius grows by √2.4")
    else:
        out.append("`radius_scaled` is not 0.3 mm (or its section) times √(3000/1250)")
    if _close(nxt, ref_next):
        pass
    elif _close(nxt, lim.maximum):
        out.append("`radius_next` is the maximum radius, 2 mm: was the strain given in µε (3000) instead of "
                   "as a strain (3000e-6)?")
    elif _close(nxt, lim.minimum):
        out.append("`radius_next` is the minimum radius: the strain is 3000e-6, not 3000e-12")
    elif _close(nxt, 0.3 * np.sqrt(factor)) or _close(nxt, start * np.sqrt(factor)):
        out.append("`radius_next` is not on a section: snap it to the nearest of the 256 sections "
                   "(PAPER.bar_radius.snap)")
    elif _close(nxt, lim.snap([0.3 * factor])[0]) or _close(nxt, lim.snap([start * factor])[0]):
        out.append("`radius_next` grew like the area: the radius grows by √(ε/εt), then snaps")
    else:
        out.append("`radius_next` is not the section update_bar_radius gives: scale, clip, then snap")
    if _close(comp, nxt) and _close(comp, ref_next):
        pass
    elif comp <= 0.3:
        out.append("`radius_next_compression` shrank: compression is a strain too, the rule uses |ε|, so a "
                   "bar at −3000 µε grows like one at +3000 µε")
    elif not _close(comp, ref_next):
        out.append("`radius_next_compression` should equal the update at +3000 µε: the rule uses |ε|")
    return out


def trabecular_block():
    """The 16 × 16 × 32 mm block of section 5.3: nodes 4 mm apart, 16 nearest neighbours, 100 N on top."""
    g = np.arange(5) * 4.0
    x, y, z = np.meshgrid(g, g, np.arange(9) * 4.0, indexing="ij")
    nodes = np.column_stack([x.ravel(), y.ravel(), z.ravel()])
    block = Structure(nodes)
    block.add_bars(knn_bars(nodes, 16), area=bar_area(0.1))
    block.fix(np.flatnonzero(nodes[:, 2] == 0))
    top = np.flatnonzero(nodes[:, 2] == nodes[:, 2].max())
    load_node = top[np.argmin(np.linalg.norm(nodes[top, :2] - 8.0, axis=1))]
    block.add_load([load_node], [0.0, 0.0, -100.0])
    return block


@_exercise("5.2", 2, "iterations_narrow, effective_bars_narrow (the block of 5.3 adapted with the lazy zone "
           "1200–1300 µε: its iterations and effective bars at convergence)",
           ("iterations_narrow", "effective_bars_narrow"))
def _ex_5_2(ns, values):
    n, bars = _array("iterations_narrow", ns["iterations_narrow"], ()), _array(
        "effective_bars_narrow", ns["effective_bars_narrow"], ())
    if not values:
        return []
    narrow = adapt(trabecular_block(), PAPER.replace(mechanostat=Mechanostat(lazy_zone=(1200e-6, 1300e-6))),
                   progress=False)
    # one iteration either way: counting states or updates; 0.1 % of the bars: the convergence test's latitude
    if abs(n - narrow.iterations) <= 1 and abs(bars - narrow.effective_bars) <= 0.001 * narrow.total_bars:
        return []
    wide = adapt(trabecular_block(), PAPER, progress=False)
    if n == wide.iterations and bars == wide.effective_bars:
        return ["these are the paper's zone's numbers (1000–1500 µε): give adapt the narrow mechanostat, "
                "PAPER.replace(mechanostat=Mechanostat(lazy_zone=(1200e-6, 1300e-6)))"]
    out = []
    if abs(n - narrow.iterations) > 1:
        out.append("`iterations_narrow` is not the number of iterations of the narrow zone's run (res.iterations)")
    if abs(bars - narrow.effective_bars) > 0.001 * narrow.total_bars:
        out.append("`effective_bars_narrow` is not the effective bars at convergence (res.effective_bars): "
                   "a removed bar (section −1) is not effective")
    return out


#: The graded exercises by key, in the order of the chapters (read-only)
EXERCISES: Mapping[str, Exercise] = MappingProxyType({
    f.exercise.key: f.exercise for f in list(globals().values())
    if isinstance(getattr(f, "exercise", None), Exercise)})
