"""The graded exercises' checks: a student's answer against the package's own reference.

A chapter's grade cell is one line, ``check("1.1", globals())``. The check reads the student's
named answer from that namespace, computes the reference with the package at grading time (the
same ``Structure``, ``update_bar_radius`` and ``adapt`` the chapter teaches), and raises
:class:`AnswerError` with one sentence per failed part saying what to look at: the common
mistakes (a radius scaled like an area, a size not snapped to a section, a strain in µε, the sign
of compression, a missing support, a force in body weights, Gruen zones numbered the wrong way)
are recognised by the number they produce. The checks of the later chapters read what the chapter
computed (its quick femur model, its study table, its Gruen-zone table), never a new long run.
Tolerances are relative, loose enough for any correct method on any machine (round-off is below
1e-12) and tight enough that none of the mistakes passes.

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
from ...method.mechanostat import PAPER, Mechanostat, bar_area, convergence, update_bar_radius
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


def bent_strip(t0, C=1e-3, E=E_BONE, b=10.0) -> Structure:
    """The free 40 × 10 mm strip of section 5.5 in pure bending: surface strain C/t² (C in mm²)."""
    x, y = np.meshgrid(np.linspace(0, 40, 5), np.linspace(0, b, 2), indexing="ij")
    pts = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    k = np.arange(len(pts)).reshape(5, 2)
    tri = [[k[i, 0], k[i + 1, 0], k[i + 1, 1]] for i in range(4)] + [[k[i, 0], k[i + 1, 1], k[i, 1]] for i in range(4)]
    st = Structure(pts)
    st.add_shells(np.array(tri), t0, E=E, nu=0.3)
    st.fix([k[0, 0]], "x y z")
    st.fix([k[-1, 0]], "y z")
    st.fix([k[0, 1]], "z")
    M = C * E * b / 6
    for end, sign in ((k[0], 1.0), (k[-1], -1.0)):
        st.add_moment(end, np.tile([0.0, sign * M / len(end), 0.0], (len(end), 1)))
    return st


def _on_section(size, limits) -> bool:
    size = np.atleast_1d(np.asarray(size, dtype=float))
    return bool(np.allclose(limits.snap(size), size, rtol=RTOL, atol=0))


@_exercise("5.3", 2, "thickness_half (mm, shape (2,): the strip's converged thickness with shell_exponent ½, "
           "started at 0.2 and at 3 mm), linear_pair (mm, shape (2,): the two thicknesses the linear rule "
           "alternates between from 3 mm, smaller first)", ("thickness_half", "linear_pair"))
def _ex_5_3(ns, values):
    half, pair = _array("thickness_half", ns["thickness_half"], (2,)), _array("linear_pair", ns["linear_pair"], (2,))
    if not values:
        return []
    lim, out = PAPER.shell_thickness, []
    ref_half = np.array([adapt(bent_strip(t0), PAPER.replace(shell_exponent=0.5), shell_thickness=t0,
                               progress=False).shell_thickness[0] for t0 in (0.2, 3.0)])
    lin = adapt(bent_strip(3.0), PAPER.replace(max_iterations=4), shell_thickness=3.0, progress=False)
    ref_pair = np.sort(lim.size_of(lin.shell_sections[[1, 2], 0]))
    if _close(half, ref_half):
        pass
    elif not _on_section(half, lim) and np.all(np.abs(half - ref_half) <= lim.step):
        out.append("`thickness_half` is √(C/εt) itself, not on a section: snap it to the nearest of the "
                   "256 thickness sections (PAPER.shell_thickness.snap), as adapt does")
    else:
        out.append("`thickness_half` is not the converged thickness of the strip with shell_exponent = 0.5")
    if _close(np.sort(pair), ref_pair):
        if not _close(pair, ref_pair):
            out.append("`linear_pair` is in the wrong order: the smaller thickness first")
    elif _close(np.sort(pair), np.sort([3.0, 1e-3 / (TARGET * 3.0)]), rtol=0.05) and not _on_section(pair, lim):
        out.append("`linear_pair` is the pair by hand, 3 mm and C/(εt·3 mm), not snapped: adapt snaps every "
                   "thickness to a section, so read the pair from res.shell_sections after the first update")
    else:
        out.append("`linear_pair` is not the 2-cycle of the linear rule from 3 mm: run adapt with "
                   "PAPER.replace(max_iterations=4) and read the thicknesses of updates 1 and 2")
    return out


def move_limited_sections(structure, move_limit=None, p=PAPER) -> np.ndarray:
    """The paper's iteration on a bar structure with the area factor clipped to [1/µ, µ] (µ = ``move_limit``).

    Returns the section index of every state (-1 = removed); ``move_limit=None`` is the paper's rule.
    Built on :func:`update_bar_radius`: a clipped factor is a clipped strain, the removal and the
    regrowth read the strain itself.
    """
    lim, m = p.bar_radius, p.mechanostat
    sections = [lim.section_index(np.full(len(structure.bars), p.initial_bar_radius))]
    for i in range(p.max_iterations + 1):
        r = lim.size_of(sections[-1])
        structure.set_bar_area(bar_area(r))
        e = np.abs(structure.solve().bar_strain)
        if i > 0:
            c = convergence(lim.size_of(sections[-2]), r, params=p)
            if c.converged:
                break
        if i == p.max_iterations:
            break
        e_limited = e if move_limit is None else np.where(
            m.in_lazy_zone(e), e, m.target_strain * np.clip(e / m.target_strain, 1 / move_limit, move_limit))
        new = lim.section_index(update_bar_radius(r, e_limited, p))
        plain = lim.section_index(update_bar_radius(r, e, p))
        # removal and regrowth read the strain itself, not the clipped one
        gone = (sections[-1] == -1) | ((sections[-1] == 0) & (e < m.resorption_strain))
        new[gone] = plain[gone]
        sections.append(new)
    return np.array(sections)


def trabecular_volume(structure, sections, p=PAPER) -> np.ndarray:
    """The volume (mm³) of the effective bars, Σ πr²L, of each state of ``sections``."""
    r = p.bar_radius.size_of(sections)
    return np.sum(np.where(sections >= 0, bar_area(r), 0.0) * structure.bar_length, axis=-1)


@_exercise("5.4", 2, "volume_first_paper, volume_first_limited (mm³, the block's trabecular volume after the "
           "first update, the paper's rule and the move limit µ = 2), volume_converged_paper, "
           "volume_converged_limited (mm³, at convergence), iterations_paper, iterations_limited",
           ("volume_first_paper", "volume_first_limited", "volume_converged_paper", "volume_converged_limited",
            "iterations_paper", "iterations_limited"))
def _ex_5_4(ns, values):
    names = EXERCISES["5.4"].names
    got = {n: _array(n, ns[n], ()) for n in names}
    if not values:
        return []
    block, out = trabecular_block(), []
    for rule, mu in (("paper", None), ("limited", 2.0)):
        s = move_limited_sections(block, mu)
        vol, r = trabecular_volume(block, s), PAPER.bar_radius.size_of(s)
        radius_only = np.sum(np.where(s >= 0, r, 0.0) * block.bar_length, axis=-1)
        for when, i in (("first", 1), ("converged", -1)):
            name, v = f"volume_{when}_{rule}", got[f"volume_{when}_{rule}"]
            # 0.1 %: a bar more or less at convergence (the test's latitude), round-off far below
            if _close(v, vol[i], rtol=1e-3):
                continue
            if _close(v, radius_only[i], rtol=1e-3):
                out.append(f"`{name}` sums r·L: a bar's volume is its area πr² times its length")
            else:
                out.append(f"`{name}` is not the trabecular volume Σ πr²L of the effective bars "
                           f"{'after the first update' if i == 1 else 'at convergence'}")
        n = got[f"iterations_{rule}"]
        if abs(n - (len(s) - 1)) > 1:
            out.append(f"`iterations_{rule}` is not the number of updates to convergence"
                       + (": clip the area factor to [1/2, 2], not the radius" if mu else ""))
    return out


# --- chapter 3: the crane, the ground structure and the LP -------------------------------------

@_exercise("3.1", 2, "volume_ratio (the widget's crane adapted at 2500 µε over the one at 1250 µε: "
           "V(2500 µε)/V(1250 µε), measured)", ("volume_ratio",))
def _ex_3_1(ns, values):
    from ...plane import adapted_crane

    ratio = _array("volume_ratio", ns["volume_ratio"], ())
    if not values:
        return []
    ref = adapted_crane(target_strain=2500e-6)["volume"] / adapted_crane()["volume"]
    # 1e-4: two adapted volumes divided (each converged section for section); the fully stressed 0.5 is 1 % off
    if _close(ratio, ref, rtol=1e-4):
        return []
    if _close(ratio, 0.5, rtol=1e-9):
        return ["`volume_ratio` is the fully stressed prediction, ½: run plane.adapted_crane(target_strain=2500e-6) "
                "and divide the two volumes"]
    if _close(ratio, 1 / ref, rtol=1e-4):
        return ["`volume_ratio` is upside down: V(2500 µε) over V(1250 µε), a number below 1"]
    return ["`volume_ratio` is not V(2500 µε)/V(1250 µε) of plane.adapted_crane: d['volume'] of each design"]


#: the grids of section 3.4's Michell half-wheel: spacings R/4 to R/10
MICHELL_DIVISIONS = (4, 6, 8, 10)


def michell_excess(divisions=MICHELL_DIVISIONS, R=1.0, P=1.0) -> np.ndarray:
    """V/V_Michell − 1 of the ground-structure LP of the half-wheel at each grid spacing R/div."""
    from ...plane import layout as lo

    exact = lo.michell_half_wheel_volume(P, R, 1.0)
    out = []
    for div in divisions:
        nodes, fixed, load = lo.michell_problem(R, div, P)
        out.append(lo.optimise_layout(nodes, lo.all_pairs(nodes), fixed, load, sigma_t=1.0).volume / exact - 1)
    return np.array(out)


@_exercise("3.2", 2, "rate (the slope of ln(V/V_Michell − 1) fitted against ln(spacing), spacings R/4, R/6, "
           "R/8, R/10)", ("rate",))
def _ex_3_2(ns, values):
    rate = _array("rate", ns["rate"], ())
    if not values:
        return []
    excess, h = michell_excess(), 1.0 / np.array(MICHELL_DIVISIONS)
    ref = np.polyfit(np.log(h), np.log(excess), 1)[0]
    # 1e-3: the LP volumes are exact to the solver's ~1e-9, the excesses ~1e-2, the fit's slope far inside
    if _close(rate, ref, rtol=1e-3):
        return []
    if _close(rate, -ref, rtol=1e-3):
        return ["`rate` has the wrong sign: fit against the spacing R/div, not the number of divisions div "
                "(the excess falls as the spacing falls, a positive slope)"]
    if _close(rate, np.polyfit(np.log(h), np.log(excess + 1), 1)[0], rtol=1e-3):
        return ["`rate` fits ln(V/V_Michell), not ln(V/V_Michell − 1): the excess over the optimum is what "
                "falls like a power of the spacing"]
    if _close(rate, np.polyfit(np.log(h[-2:]), np.log(excess[-2:]), 1)[0], rtol=1e-3):
        return ["`rate` is the local slope of the two finest grids: fit all four, the local slopes scatter"]
    return ["`rate` is not the fitted slope of ln(V/V_Michell − 1) against ln(R/div): np.polyfit(..., 1)[0]"]


#: the four-bar fan of section 3.3: node 0, then the wall; P = σ = 1, E εt = σ
FAN = dict(nodes=np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0], [0.0, -1.0], [0.0, 2.0]]),
           bars=np.array([[0, 1], [0, 2], [0, 3], [0, 4]]), P=1.0, sigma=1.0, E=1000.0, target=1e-3)
#: the load directions of exercise 3.3 (degrees from straight down, towards the wall)
FAN_ANGLES = (0.0, 20.0, 45.0, 70.0, 90.0, 135.0, 160.0)


def fan_load(angle_deg) -> np.ndarray:
    """The fan's load P at ``angle_deg`` from straight down, turned towards the wall (N)."""
    a = np.radians(angle_deg)
    return FAN["P"] * np.array([-np.sin(a), -np.cos(a)])


def fan_lp_volume(cases) -> float:
    """The minimum volume of the fan's bars carrying each load case of ``cases`` in turn (one area per bar)."""
    from scipy.optimize import linprog

    from ...plane.layout import bar_geometry, equilibrium_matrix

    x, b, sigma = FAN["nodes"], FAN["bars"], FAN["sigma"]
    length, _ = bar_geometry(x, b)
    B = equilibrium_matrix(x, b).toarray()[:2]            # node 0's two free directions
    m, n = len(b), len(cases)
    cost = np.r_[length, np.zeros(m * n)]                 # x = [a, q_1, ..., q_n]
    A_eq, A_ub = np.zeros((2 * n, m * (1 + n))), []
    for c in range(n):
        A_eq[2 * c:2 * c + 2, m * (1 + c):m * (2 + c)] = B
        for sign in (1.0, -1.0):                          # ±q_c − σ a ≤ 0
            row = np.zeros((m, m * (1 + n)))
            row[:, :m], row[:, m * (1 + c):m * (2 + c)] = -sigma * np.eye(m), sign * np.eye(m)
            A_ub.append(row)
    res = linprog(cost, A_ub=np.vstack(A_ub), b_ub=np.zeros(2 * n * m), A_eq=A_eq, b_eq=np.concatenate(cases),
                  bounds=[(0, None)] * m + [(None, None)] * (m * n), method="highs")
    return float(res.fun)


def fan_fully_stressed(cases, updates=300, floor=1e-9) -> np.ndarray:
    """The fan's bar areas after ``updates`` resizes by the envelope of |strain| over ``cases`` (mm²)."""
    s = Structure(FAN["nodes"])
    s.add_bars(FAN["bars"], area=1.0, E=FAN["E"])
    s.fix([1, 2, 3, 4])
    area = np.ones(len(FAN["bars"]))
    for _ in range(updates):
        s.set_bar_area(area)
        envelope = np.zeros(len(area))
        for f in cases:
            s.clear_loads()
            s.add_load([0], f)
            envelope = np.maximum(envelope, np.abs(s.solve().bar_strain))
        area = np.maximum(area * envelope / FAN["target"], floor)
    return area


def _fan_lengths():
    return np.linalg.norm(FAN["nodes"][FAN["bars"][:, 1]] - FAN["nodes"][FAN["bars"][:, 0]], axis=1)


@_exercise("3.3", 2, "volumes_lp, volumes_fsd (mm³, shape (7,): the fan's LP volume and its fully stressed "
           "volume Σ l·a for the load at 0, 20, 45, 70, 90, 135 and 160° from straight down, towards the wall)",
           ("volumes_lp", "volumes_fsd"))
def _ex_3_3(ns, values):
    n = len(FAN_ANGLES)
    lp, fsd = _array("volumes_lp", ns["volumes_lp"], (n,)), _array("volumes_fsd", ns["volumes_fsd"], (n,))
    if not values:
        return []
    ref_lp = np.array([fan_lp_volume([fan_load(a)]) for a in FAN_ANGLES])
    areas = [fan_fully_stressed([fan_load(a)]) for a in FAN_ANGLES]
    ref_fsd, no_length = np.array([a @ _fan_lengths() for a in areas]), np.array([a.sum() for a in areas])
    out = []
    for name, got, ref in (("volumes_lp", lp, ref_lp), ("volumes_fsd", fsd, ref_fsd)):
        # 1e-6: the LP is exact to the solver, the floored loop's fixed point to far better than that
        if _close(got, ref, rtol=1e-6):
            continue
        if _close(got, no_length, rtol=1e-6):      # the LP's areas are the fixed point's (the two agree)
            out.append(f"`{name}` sums the areas: the volume is Σ l·a, each area times its bar's length")
        else:
            out.append(f"`{name}` is not the {'LP' if name == 'volumes_lp' else 'fully stressed'} volume for the "
                       "seven directions: the load P(−sin α, −cos α) at node 0"
                       + ("" if name == "volumes_lp" else ", 300 updates, the areas floored at 1e-9"))
    return out


@_exercise("3.4", 2, "volume_two_lp (mm³, the two-case LP's minimum volume), volume_two_fsd (mm³, the envelope "
           "fully stressed design's volume Σ l·a), for P down and P towards the wall at different times",
           ("volume_two_lp", "volume_two_fsd"))
def _ex_3_4(ns, values):
    lp, fsd = _array("volume_two_lp", ns["volume_two_lp"], ()), _array("volume_two_fsd", ns["volume_two_fsd"], ())
    if not values:
        return []
    down, push = fan_load(0.0), fan_load(90.0)
    out, lengths = [], _fan_lengths()
    ref_lp = fan_lp_volume([down, push])
    if _close(lp, ref_lp, rtol=1e-6):
        pass
    elif _close(lp, fan_lp_volume([down]) + fan_lp_volume([push]), rtol=1e-6):
        out.append("`volume_two_lp` adds the two one-case optima: in the two-case LP one area serves both "
                   "cases (−σa ≤ q_c ≤ σa for each c), so a bar used by both is paid for once")
    elif _close(lp, fan_lp_volume([down + push]), rtol=1e-6):
        out.append("`volume_two_lp` applies both loads at once: they act at different times, one equilibrium "
                   "Bq_c = f_c per case")
    else:
        out.append("`volume_two_lp` is not the two-case LP's minimum: areas a and forces q_1, q_2, "
                   "minimise Σ l·a")
    ref_fsd = fan_fully_stressed([down, push]) @ lengths
    if _close(fsd, ref_fsd, rtol=1e-6):
        pass
    elif _close(fsd, fan_fully_stressed([down + push]) @ lengths, rtol=1e-6):
        out.append("`volume_two_fsd` applies both loads at once: clear_loads() before each case and resize "
                   "each bar by the larger of its two strains")
    elif _close(fsd, ref_lp, rtol=1e-6):
        out.append("`volume_two_fsd` is the LP's volume: run the envelope loop, its fixed point keeps the "
                   "horizontal bar and is heavier")
    else:
        out.append("`volume_two_fsd` is not the envelope design's Σ l·a: each bar resized by the larger "
                   "|strain| of its two cases, 300 updates, areas floored at 1e-9")
    return out


#: exercise 3.5's pair: the bone bar's force N (N) and the insert's stiffness E_s A_s (N)
PAIR_35 = dict(N=100.0, EsAs=40000.0)


@_exercise("3.5", 2, "area_left (mm²: the fully stressed bone area beside an insert of E_sA_s = 40,000 N, the pair "
           "carrying N = 100 N), stiffness_no_bone (N: the smallest E_sA_s that leaves no bone beside that bar)",
           ("area_left", "stiffness_no_bone"))
def _ex_3_5(ns, values):
    area, stiff = _array("area_left", ns["area_left"], ()), _array("stiffness_no_bone", ns["stiffness_no_bone"], ())
    if not values:
        return []
    N, K, E = PAIR_35["N"], PAIR_35["EsAs"], E_BONE
    # one strain for the pair: N = (E A_b + E_s A_s) εt, so the insert takes away the area E_s A_s/E
    ref, ref_k = N / (E * TARGET) - K / E, N / TARGET
    out = []
    if _close(area, ref):
        pass
    elif _close(area, N / (E * TARGET) + K / E):
        out.append("`area_left` adds the insert's area: the insert carries part of N, so it takes bone away, "
                   "A_b = N/(E εt) − E_sA_s/E")
    elif _close(area, N / (E * TARGET) - K):
        out.append("`area_left` subtracts E_sA_s itself: it is a stiffness in N, the area it replaces is E_sA_s/E")
    elif _close(area, N / (E * TARGET)):
        out.append("`area_left` is the bar without the insert: the pair shares the strain, and the insert "
                   "carries E_sA_s·εt of N")
    elif _close(area, N / (E * TARGET * 1e6) - K / E):
        out.append("`area_left` uses the target in µε: εt is 1250e-6")
    else:
        out.append("`area_left` is not N/(E εt) − E_sA_s/E")
    if _close(stiff, ref_k):
        pass
    elif _close(stiff, ref_k / E):
        out.append("`stiffness_no_bone` is an area: give the stiffness E_sA_s in N, N/εt")
    elif _close(stiff, ref_k * 1e-6):
        out.append("`stiffness_no_bone` uses the target in µε: εt is 1250e-6")
    else:
        out.append("`stiffness_no_bone` is not the E_sA_s at which the bone area N/(E εt) − E_sA_s/E reaches zero")
    return out


# --- chapter 2: the shells ------------------------------------------------------------------------

def end_loaded_strip(t, E=1000.0, m=2.0, load="moment") -> np.ndarray:
    """The stimulus (strain) of the strip of section 2.6 (10 × 1 mm, 5 facets, thickness t mm) under an
    end moment m (N·mm per mm of width) or, ``load="force"``, an end force of m N per mm of width."""
    from ...fe import benchmark_models

    nodes, conn = benchmark_models.rectangle_mesh(10.0, 1.0, 5, 1)
    nodes[:, 1] -= 0.5
    s = Structure(nodes)
    s.add_shells(conn, t, E=E, nu=0.3)
    root, tip = np.flatnonzero(nodes[:, 0] == 0), np.flatnonzero(np.isclose(nodes[:, 0], 10.0))
    s.fix(root, "x z ry rz")
    s.fix(root[:1], "y")
    if load == "moment":
        s.add_moment(tip, [0.0, m / 2, 0.0])
    else:
        s.add_load(tip, [m / 2, 0.0, 0.0])
    return s.solve().shell_strain


@_exercise("2.1", 2, "strain_thin (strain, the stimulus of a facet of the 0.25 mm strip under the moment), "
           "ratio_bending, ratio_membrane (the stimulus at 0.25 mm over the one at 0.5 mm, bent by the moment "
           "and stretched by the force)", ("strain_thin", "ratio_bending", "ratio_membrane"))
def _ex_2_1(ns, values):
    thin = _array("strain_thin", ns["strain_thin"], ())
    bend, membrane = _array("ratio_bending", ns["ratio_bending"], ()), _array("ratio_membrane", ns["ratio_membrane"], ())
    if not values:
        return []
    out = []
    e_thin = end_loaded_strip(0.25)[0]
    ref_bend = e_thin / end_loaded_strip(0.5)[0]
    ref_membrane = end_loaded_strip(0.25, load="force")[0] / end_loaded_strip(0.5, load="force")[0]
    if _close(thin, e_thin):
        pass
    elif _close(thin, e_thin * 1e6):
        out.append("`strain_thin` is in µε: give the strain itself (r.shell_strain), not a million times it")
    elif _close(thin, -e_thin):
        out.append("`strain_thin` has a sign: the stimulus is the largest |principal strain|, positive")
    else:
        out.append("`strain_thin` is not the 0.25 mm strip's stimulus r.shell_strain[0] under the end moment")
    for name, got, ref, other in (("ratio_bending", bend, ref_bend, ref_membrane),
                                  ("ratio_membrane", membrane, ref_membrane, ref_bend)):
        if _close(got, ref):
            continue
        if _close(got, other):
            out.append(f"`{name}` is the {'membrane' if name == 'ratio_bending' else 'bending'} ratio: a face "
                       "strain in bending is 6m/(Et²), with the square of t; a membrane strain N/(Etb) has t once")
        elif _close(got, 1 / ref):
            out.append(f"`{name}` is upside down: the thin strip's stimulus over the thick one's, above 1")
        else:
            out.append(f"`{name}` is not the ratio of the two stimuli")
    return out


def cst_errors(limit=0.05, target=0.1081, max_doublings=8):
    """The CST's relative errors on the in-plane cantilever, meshes 6 × 1 doubled until within ``limit``.

    Returns (errors, (n, ny)) of the doublings run, the last mesh the first within ``limit``.
    """
    from ...fe import benchmark_models

    errors = []
    for k in range(max_doublings):
        n, ny = 6 * 2**k, 2**k
        errors.append(abs(benchmark_models.straight_cantilever("in-plane", "cst", n=n, ny=ny)[2] / target - 1))
        if errors[-1] < limit:
            return np.array(errors), (n, ny)
    raise FemurbookError(f"the CST did not come within {limit:.0%} of {target} in {max_doublings} doublings")


@_exercise("2.2", 2, "triangles_cst (the triangles of the first doubled mesh whose CST tip deflection is within "
           "5 % of 0.1081), error_ratio_cst (the error of the mesh before it over its own: the fall per halving "
           "of h)", ("triangles_cst", "error_ratio_cst"))
def _ex_2_2(ns, values):
    tri, ratio = _array("triangles_cst", ns["triangles_cst"], ()), _array("error_ratio_cst", ns["error_ratio_cst"], ())
    if not values:
        return []
    errors, (n, ny) = cst_errors()
    out = []
    if tri == 2 * n * ny:
        pass
    elif tri == n * ny:
        out.append("`triangles_cst` counts the cells: each of the n × ny cells is two triangles")
    elif tri in (2 * n * ny // 4, n * ny // 4):
        out.append("`triangles_cst` stops one doubling early: the error must be below 5 %")
    else:
        out.append("`triangles_cst` is not the triangle count of the first mesh within 5 %: double n and ny "
                   "together from 6 × 1, and count 2·n·ny")
    ref = errors[-2] / errors[-1]
    if _close(ratio, ref):
        pass
    elif _close(ratio, 1 / ref):
        out.append("`error_ratio_cst` is upside down: the coarser mesh's error over the finer one's, near 4")
    else:
        out.append("`error_ratio_cst` is not the ratio of the last two errors |v/0.1081 − 1|")
    return out


@_exercise("2.3", 2, "cst_k(xy, t, E, nu) (a function: the 6 × 6 plane-stress membrane stiffness, N/mm, of the "
           "triangle with corners xy, shape (3, 2) in mm)", ("cst_k",))
def _ex_2_3(ns, values):
    from ...fe import shells

    cst_k = ns["cst_k"]
    if not callable(cst_k):
        return ["`cst_k` should be a function cst_k(xy, t, E, nu)"]
    rng = np.random.default_rng(23)
    out = []
    for t in (1.0, 0.4, 2.5):
        xy = rng.normal(size=(3, 2)) * 5
        (x1, y1), (x2, y2), (x3, y3) = xy
        area = 0.5 * ((x2 - x1) * (y3 - y1) - (x3 - x1) * (y2 - y1))
        if area < 0:                                            # corners anticlockwise, as the shells number them
            xy, area = xy[[0, 2, 1]], -area
        try:
            k = _array("cst_k(xy, t, E, nu)", cst_k(xy.copy(), t, E_BONE, 0.3), (6, 6))
        except AnswerError as err:
            return [str(err)]
        except Exception as exc:
            return [f"`cst_k` raised {type(exc).__name__}: {exc}"]
        if not values:
            return []
        ref = shells.cst_membrane(xy, t=t, E=E_BONE, nu=0.3)
        if _close(k, ref):
            continue
        if _close(k, ref * 4 * area**2):
            out.append("`cst_k` is (2A)² too large: the entries of B are the side projections divided by 2A")
        elif _close(k, ref / t):
            out.append("`cst_k` leaves out the thickness: K = t·A·BᵀDB")
        elif _close(k, ref / area):
            out.append("`cst_k` leaves out the area: K = t·A·BᵀDB")
        else:
            out.append("`cst_k` is not the CST's stiffness t·A·BᵀDB with the plane-stress D = E/(1−ν²)[[1, ν, 0], "
                       "[ν, 1, 0], [0, 0, (1−ν)/2]]")
        break
    return out


@_exercise("2.4", 2, "path_linear, path_sqrt (mm, shape (5,): the strip's thickness at the start, 0.5 mm, and "
           "after each of four updates, by the linear rule and by the square-root rule, unsnapped)",
           ("path_linear", "path_sqrt"))
def _ex_2_4(ns, values):
    lin, sq = _array("path_linear", ns["path_linear"], (5,)), _array("path_sqrt", ns["path_sqrt"], (5,))
    if not values:
        return []

    def path(exponent, snap=False):
        t, out = 0.5, [0.5]
        for _ in range(4):
            t = t * (end_loaded_strip(t, E=E_BONE)[0] / TARGET) ** exponent
            t = PAPER.shell_thickness.snap([t])[0] if snap else t
            out.append(t)
        return np.array(out)

    out, e0 = [], end_loaded_strip(0.5, E=E_BONE)[0]
    for name, got, p in (("path_linear", lin, 1.0), ("path_sqrt", sq, 0.5)):
        ref = path(p)
        if _close(got, ref):
            continue
        if _close(got, path(1.5 - p)):
            out.append(f"`{name}` follows the {'square-root' if p == 1 else 'linear'} rule: the linear rule is "
                       "t·ε/εt, the square-root rule t·(ε/εt)^½")
        elif _close(got[1], 0.5 * (e0 * 1e6 / TARGET) ** p):
            out.append(f"`{name}` grew by a million: ε/εt with both strains as strains (1250e-6), not ε in µε")
        elif _close(got[1:], path(p, snap=True)[1:], rtol=1e-9) and not _close(got, ref):
            out.append(f"`{name}` is snapped to sections: this exercise applies the rule by hand, unsnapped")
        else:
            out.append(f"`{name}` is not the thickness path t(i+1) = t(i)(ε(i)/εt)^p from 0.5 mm, E = 18,000 MPa, "
                       "m = 2 N·mm/mm")
    return out


# --- chapter 4: the femur model -------------------------------------------------------------------

def _model(key, ns):
    """The chapter's femur model (``model``, from femur.build_model()) the answer is about."""
    model = ns.get("model")
    if model is None or not hasattr(model, "bars") or not hasattr(model, "nodes"):
        raise AnswerError(f"Exercise {key}: `model` is not the chapter's femur model: run the chapter from the top "
                          "(model = femur.build_model()) before the exercise")
    return model


@_exercise("4.1", 2, "bars_predicted (the number of bars predicted from the node count and the mean "
           "connectivity alone)", ("bars_predicted",))
def _ex_4_1(ns, values):
    got = _array("bars_predicted", ns["bars_predicted"], ())
    if not values:
        return []
    from ...method.network import connectivity

    model = _model("4.1", ns)
    m = len(model.bars)
    n_c = len(model.nodes) * connectivity(model.bars, len(model.nodes)).mean()
    if abs(got - m) < 0.5:          # the prediction n·c̄/2 is exact up to the round-off of the mean
        return []
    if abs(got - n_c) < 1:
        return ["`bars_predicted` is n·c̄: every bar has two ends, so it is counted at both nodes; halve it"]
    if abs(got - len(model.nodes) * 16) < 1:
        return ["`bars_predicted` is n·k, the picks: a pair of nodes that pick each other is one bar, and the "
                "mean connectivity counts it so; use n·c̄/2"]
    return ["`bars_predicted` is not n·c̄/2 of the model's nodes and mean connectivity"]


@_exercise("4.2", 2, "bars_8 (the bars of the 8-nearest-neighbour network of the model's nodes), "
           "min_connectivity_8 (its smallest connectivity)", ("bars_8", "min_connectivity_8"))
def _ex_4_2(ns, values):
    got, low = _array("bars_8", ns["bars_8"], ()), _array("min_connectivity_8", ns["min_connectivity_8"], ())
    if not values:
        return []
    from ...method.network import connectivity

    model = _model("4.2", ns)
    bars8 = knn_bars(model.nodes, 8)
    out = []
    if got == len(bars8):
        pass
    elif got == 8 * len(model.nodes):
        out.append("`bars_8` is n·8, the picks: a pair of nodes that pick each other is one bar")
    elif abs(got - len(model.bars) / 2) < 1:
        out.append("`bars_8` is half the 16-neighbour count: the share of mutual picks changes with k, "
                   "build the network with knn_bars(model.nodes, 8) and count")
    else:
        out.append("`bars_8` is not len(knn_bars(model.nodes, 8))")
    if low != connectivity(bars8, len(model.nodes)).min():
        out.append("`min_connectivity_8` is not the smallest connectivity of the 8-neighbour network: every "
                   "node keeps at least the 8 it picked")
    return out


@_exercise("4.3", 2, "bars_lost (how many fewer bars the network of the internal nodes has than the model), "
           "joint_nodes_with_bar (the joint-contact nodes that keep a trabecular bar)",
           ("bars_lost", "joint_nodes_with_bar"))
def _ex_4_3(ns, values):
    lost, kept = _array("bars_lost", ns["bars_lost"], ()), _array("joint_nodes_with_bar", ns["joint_nodes_with_bar"], ())
    if not values:
        return []
    model = _model("4.3", ns)
    interior = np.setdiff1d(np.arange(len(model.nodes)), model.surface_nodes)
    internal = interior[knn_bars(model.nodes[interior], 16)]
    jcf = model.load_groups["joint_contact"]
    out = []
    ref_lost = len(model.bars) - len(internal)
    if lost == ref_lost:
        pass
    elif lost == len(internal):
        out.append("`bars_lost` is the count of the internal network itself: give how many fewer bars it has")
    elif lost == -ref_lost:
        out.append("`bars_lost` has the wrong sign: the model loses bars, a positive number")
    elif lost == np.sum(np.any(np.isin(model.bars, model.surface_nodes), axis=1)):
        out.append("`bars_lost` counts the model's bars that touch the surface: the internal nodes pick their 16 "
                   "nearest neighbours among themselves, a new network (knn_bars(model.nodes[interior], 16)), not "
                   "the old one with surface bars dropped")
    else:
        out.append("`bars_lost` is not the difference in bar count, len(model.bars) − len(internal network)")
    if kept != np.isin(jcf, internal.ravel()).sum():
        out.append("`joint_nodes_with_bar` is not the count of model.load_groups['joint_contact'] nodes in the "
                   "internal network: the joint force acts on surface nodes")
    return out


# --- chapter 6: the converged femur ---------------------------------------------------------------

def _run(key, ns, names=("result",)):
    """The chapter's converged run (``result``, and ``nodes``, ``bars``, ``lm`` where asked) the answer reads."""
    missing = [n for n in names if n not in ns]
    if missing:
        raise AnswerError(f"Exercise {key}: {', '.join(f'`{n}`' for n in missing)} not defined: run the chapter "
                          "from the top (it reads the converged run with load_run) before the exercise")
    return [ns[n] for n in names]


@_exercise("6.1", 2, "volume_share_at_min (the share, 0–1, of the trabecular volume in the effective bars at the "
           "minimum radius)", ("volume_share_at_min",))
def _ex_6_1(ns, values):
    from ...method.adaptation import trabecular_volume

    got = _array("volume_share_at_min", ns["volume_share_at_min"], ())
    if not values:
        return []
    (result,) = _run("6.1", ns)
    par, sec = result.params, result.bar_sections[-1]
    at_min = (sec == 0)
    r_without = np.where(at_min, par.near_zero_radius, result.bar_radius)
    total = trabecular_volume(result.bar_radius, result.bar_length, par)
    ref = 1 - trabecular_volume(r_without, result.bar_length, par) / total
    if _close(got, ref, rtol=1e-6):
        return []
    eff = sec != -1
    if _close(got, at_min.sum() / eff.sum(), rtol=1e-6):
        return ["`volume_share_at_min` is the share of the bars: weigh each bar by its volume πr²L, and the "
                "thinnest bars weigh least"]
    r_eff = np.where(eff, result.bar_radius, 0.0)
    if _close(got, np.sum((r_eff * result.bar_length)[at_min]) / np.sum(r_eff * result.bar_length), rtol=1e-6):
        return ["`volume_share_at_min` weighs the bars by r·L: a bar's volume goes with its area, πr², not its radius"]
    if _close(got, 100 * ref, rtol=1e-6):
        return ["`volume_share_at_min` is in per cent: give the share as a fraction between 0 and 1"]
    return ["`volume_share_at_min` is not 1 − V(without the minimum-radius bars)/V: set their radius to "
            "par.near_zero_radius and recompute trabecular_volume"]


@_exercise("6.2", 2, "removed_300 (the effective bars one more update of the converged femur removes with the "
           "resorption strain at 300 µε)", ("removed_300",))
def _ex_6_2(ns, values):
    got = _array("removed_300", ns["removed_300"], ())
    if not values:
        return []
    (result,) = _run("6.2", ns)
    par, sec = result.params, result.bar_sections[-1]
    eff = sec != -1

    def removed(strain):
        p = par.replace(mechanostat=Mechanostat(resorption_strain=strain))
        nxt = p.bar_radius.section_index(update_bar_radius(result.bar_radius, result.bar_strain, p))
        return int(np.sum(eff & (nxt == -1))), int(np.sum(nxt == -1))

    ref, with_removed = removed(300e-6)
    if got == ref:
        return []
    if got == removed(par.mechanostat.resorption_strain)[0] and ref != got:
        return ["`removed_300` is the count at the paper's 250 µε: give update_bar_radius the parameters with "
                "Mechanostat(resorption_strain=300e-6)"]
    if got == with_removed:
        return ["`removed_300` counts the bars already removed too: count the effective bars (section ≠ −1) "
                "that the update removes"]
    if got == int(np.sum(sec == 0)):
        return ["`removed_300` is every bar at the minimum radius: only those strained below 300 µε go"]
    return ["`removed_300` is not the effective bars at section −1 after update_bar_radius with 300 µε"]


def shuffled_head(result, nodes, bars, lm, seed=1):
    """Exercise 6.3's femur: the head's effective bar volumes and strains dealt out at random once.

    Returns (area, strain, in_head): the bars' areas (mm², volume over length), strains and head mask.
    """
    mids = 0.5 * (nodes[bars[:, 0]] + nodes[bars[:, 1]])
    in_head = np.linalg.norm(mids - np.asarray(lm["head_centre"]), axis=1) < lm["head_radius"]
    idx = np.flatnonzero(in_head)
    perm = idx[np.random.default_rng(seed).permutation(idx.size)]
    eff = result.bar_sections[-1] != -1
    v = np.where(eff, bar_area(result.bar_radius) * result.bar_length, 0.0)
    e = np.asarray(result.bar_strain, float).copy()
    v[idx], e[idx] = v[perm], e[perm]
    return v / result.bar_length, e, in_head


@_exercise("6.3", 2, "angle_shuffled (degrees: the mean angle of the compressive group to the joint force in the "
           "head shuffled once with seed 1), null_min_shuffled (degrees: the smallest angle of its null model, "
           "20 shuffles)", ("angle_shuffled", "null_min_shuffled"))
def _ex_6_3(ns, values):
    from ...femur import TABLE1
    from ...results.anatomy import bar_groups_null

    angle, low = _array("angle_shuffled", ns["angle_shuffled"], ()), _array("null_min_shuffled", ns["null_min_shuffled"], ())
    if not values:
        return []
    result, nodes, bars, lm = _run("6.3", ns, ("result", "nodes", "bars", "lm"))
    area, strain, in_head = shuffled_head(result, nodes, bars, lm)
    gs = bar_groups_null(nodes, bars, area, strain, region=in_head, reference=TABLE1["joint_contact"], shuffles=20)
    ref, ref_low = gs["observed"]["compression"]["mean_angle_deg"], gs["null_angles_deg"]["compression"].min()
    out = []
    # 1e-6: the same seeds give the same bars; an angle from an eigenvector is exact far below that
    if not _close(angle, ref):
        eff = result.bar_sections[-1] != -1
        unshuffled = bar_groups_null(nodes, bars, np.where(eff, bar_area(result.bar_radius), 0.0),
                                     result.bar_strain, region=in_head, reference=TABLE1["joint_contact"],
                                     shuffles=1)["observed"]["compression"]["mean_angle_deg"]
        if _close(angle, unshuffled):
            out.append("`angle_shuffled` is the converged femur's own angle: deal the head's (volume, strain) "
                       "pairs out at random first, np.random.default_rng(1).permutation")
        elif _close(angle, gs["observed"]["tension"]["mean_angle_deg"]):
            out.append("`angle_shuffled` is the tensile group's angle: compression is the negative strain")
        else:
            out.append("`angle_shuffled` is not gs['observed']['compression']['mean_angle_deg'] of the shuffled head")
    if not _close(low, ref_low):
        out.append("`null_min_shuffled` is not the smallest of gs['null_angles_deg']['compression'] (20 shuffles)")
    return out


@_exercise("6.4", 2, "sections_compression, sections_tension (the bar sections given to the renderer: the "
           "converged sections with the bars of the other sign set to NEAR_ZERO)",
           ("sections_compression", "sections_tension"))
def _ex_6_4(ns, values):
    from ...method.mechanostat import NEAR_ZERO

    (result,) = _run("6.4", ns)
    n = len(result.bar_strain)
    comp, tens = (_array(k, ns[k], (n,)) for k in ("sections_compression", "sections_tension"))
    if not values:
        return []
    s, e = result.bar_sections[-1], result.bar_strain
    ref_c, ref_t = np.where(e <= 0, s, NEAR_ZERO), np.where(e > 0, s, NEAR_ZERO)
    out = []
    if np.array_equal(comp, ref_t) and np.array_equal(tens, ref_c):
        return ["`sections_compression` and `sections_tension` are swapped: compression is the negative strain "
                "(result.bar_strain ≤ 0), extension positive"]
    for name, got, ref, keep in (("sections_compression", comp, ref_c, e <= 0), ("sections_tension", tens, ref_t, e > 0)):
        if np.array_equal(got, ref):
            continue
        if np.array_equal(got, np.where(keep, s, 0)):
            out.append(f"`{name}` sets the other bars to section 0, the minimum radius: hide them with NEAR_ZERO")
        else:
            out.append(f"`{name}` is not np.where(keep, result.bar_sections[-1], NEAR_ZERO)")
    if not out and not np.all((comp == NEAR_ZERO) | (tens == NEAR_ZERO)):
        out.append("the two pictures share bars: the masks strain ≤ 0 and strain > 0 split them")
    return out


def crossing_angles(nodes, bars, force, volume):
    """Angle (degrees, 0–90) between the main tie and the main strut direction at every node both reach,
    and the smaller of the two families' volumes there (mm³, the weight)."""
    d = nodes[bars[:, 1]] - nodes[bars[:, 0]]
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    family = (np.asarray(force) < 0).astype(int)                 # 0: tie, 1: strut
    T = np.zeros((2, len(nodes), nodes.shape[1], nodes.shape[1]))
    V = np.zeros((2, len(nodes)))
    for end in (0, 1):
        np.add.at(T, (family, bars[:, end]), volume[:, None, None] * d[:, :, None] * d[:, None, :])
        np.add.at(V, (family, bars[:, end]), volume)
    both = (V > 0).all(axis=0)
    main = np.linalg.eigh(T[:, both])[1][..., -1]
    cos = np.abs(np.einsum("ij,ij->i", main[0], main[1]))
    return np.degrees(np.arccos(np.clip(cos, 0.0, 1.0))), V[:, both].min(axis=0)


@_exercise("6.5", 2, "mean_crossing (degrees: the weighted mean crossing angle of the proximal femur's ties and "
           "struts above the minimum radius, z > −60 mm), null_crossing (degrees: the same with the signs dealt "
           "at random, seed 0)", ("mean_crossing", "null_crossing"))
def _ex_6_5(ns, values):
    mean, null = _array("mean_crossing", ns["mean_crossing"], ()), _array("null_crossing", ns["null_crossing"], ())
    if not values:
        return []
    result, nodes, bars = _run("6.5", ns, ("result", "nodes", "bars"))
    mids = 0.5 * (nodes[bars[:, 0]] + nodes[bars[:, 1]])

    def measure(proximal, signs_seed=None, weighted=True):
        v = (bar_area(result.bar_radius) * result.bar_length)[proximal]
        e = result.bar_strain[proximal]
        if signs_seed is not None:
            e = e * np.random.default_rng(signs_seed).permutation(np.sign(e))
        a, w = crossing_angles(nodes, bars[proximal], e, v)
        return np.average(a, weights=w) if weighted else a.mean()

    proximal = (result.bar_sections[-1] > 0) & (mids[:, 2] > -60.0)
    out = []
    if _close(mean, measure(proximal)):
        pass
    elif _close(mean, measure(proximal, weighted=False)):
        out.append("`mean_crossing` is the plain mean over nodes: weigh each node by the smaller family's volume")
    elif _close(mean, measure((result.bar_sections[-1] >= 0) & (mids[:, 2] > -60.0))):
        out.append("`mean_crossing` keeps the bars at the minimum radius: take the sections above 0")
    else:
        out.append("`mean_crossing` is not the weighted mean of crossing_angles over the proximal bars")
    if not _close(null, measure(proximal, signs_seed=0)):
        out.append("`null_crossing` is not the weighted mean with the signs permuted by "
                   "np.random.default_rng(0).permutation(np.sign(strain))")
    return out


# --- chapter 7: convergence -----------------------------------------------------------------------

def _coarse_femur(key, ns):
    model = ns.get("model")
    if model is None or not hasattr(model, "structure"):
        raise AnswerError(f"Exercise {key}: `model` is not the chapter's coarse femur: run the chapter from the top "
                          "(model = build_model(edge=12.0)) before the exercise")
    return model


@_exercise("7.1", 2, "iterations_paper, iterations_strict (the coarse femur's iterations with the paper's test, "
           "99 %, and with 99.5 % of the bars and shells keeping their section)",
           ("iterations_paper", "iterations_strict"))
def _ex_7_1(ns, values):
    paper, strict = _array("iterations_paper", ns["iterations_paper"], ()), _array("iterations_strict", ns["iterations_strict"], ())
    if not values:
        return []
    model = _coarse_femur("7.1", ns)
    ref = adapt(model.structure(), PAPER, progress=False).iterations
    ref_strict = adapt(model.structure(), PAPER.replace(unchanged_fraction=0.995), progress=False).iterations
    out = []
    if paper != ref:
        out.append("`iterations_paper` is not res.iterations of the coarse femur with the paper's parameters")
    if strict == ref_strict:
        pass
    elif strict < ref:
        out.append("`iterations_strict` is below the paper's count: the states do not depend on the test, and a "
                   "state that passes 99.5 % passes 99 %, so the stricter test cannot stop earlier")
    else:
        out.append("`iterations_strict` is not the iterations of adapt with PAPER.replace(unchanged_fraction=0.995)")
    return out


def coarse_trabecular_volume(model, params, radius=None) -> float:
    """The trabecular volume (mm³) of the femur ``model`` adapted with ``params`` from ``radius`` (mm)."""
    from ...results.summary import femur_summary

    r = adapt(model.structure(), params, radius, progress=False)
    return femur_summary(model.nodes, model.bars, model.shells, model.landmarks, r)["trabecular_volume_mm3"]


@_exercise("7.2", 2, "gap_paper, gap_narrow (the coarse femur's trabecular volume started at 1.0 mm over the one "
           "started at 0.1 mm, with the paper's lazy zone and with 1240–1260 µε, max_iterations 150)",
           ("gap_paper", "gap_narrow"))
def _ex_7_2(ns, values):
    paper, narrow = _array("gap_paper", ns["gap_paper"], ()), _array("gap_narrow", ns["gap_narrow"], ())
    if not values:
        return []
    model = _coarse_femur("7.2", ns)
    tight = PAPER.replace(mechanostat=Mechanostat(lazy_zone=(1240e-6, 1260e-6)), max_iterations=150)
    out = []
    for name, got, p in (("gap_paper", paper, PAPER), ("gap_narrow", narrow, tight)):
        ref = coarse_trabecular_volume(model, p, 1.0) / coarse_trabecular_volume(model, p, 0.1)
        # 1e-6: two converged runs' volumes, each a sum over the same sections
        if _close(got, ref):
            continue
        if _close(got, 1 / ref):
            out.append(f"`{name}` is upside down: the volume started at 1.0 mm over the one started at 0.1 mm")
        else:
            out.append(f"`{name}` is not V(start 1.0 mm)/V(start 0.1 mm) of the trabecular volume"
                       + (": the narrow zone is Mechanostat(lazy_zone=(1240e-6, 1260e-6)), with max_iterations=150"
                          if name == "gap_narrow" else ""))
    return out


# --- chapter 0: the definitions ---------------------------------------------------------------------

#: section 0.3's cubic lattice (mm) and the paper's femoral-head BV/TV
LATTICE_SPACING, HEAD_BVTV = 4.5, 0.534


@_exercise("0.1", 2, "r_needed (mm: the strut radius of the 4.5 mm cubic lattice whose BV/TV is the head's 0.534)",
           ("r_needed",))
def _ex_0_1(ns, values):
    r = _array("r_needed", ns["r_needed"], ())
    if not values:
        return []
    s, b = LATTICE_SPACING, HEAD_BVTV
    ref = s * np.sqrt(b / (3 * np.pi))          # BV/TV = 3πr²/s²: three struts of length s per cell of s³
    if _close(r, ref):
        return []
    if _close(r, s * np.sqrt(b / np.pi)):
        return ["`r_needed` counts one strut per cell: a cubic cell holds three struts of length s (x, y, z), "
                "BV/TV = 3πr²/s²"]
    if _close(r, s * s * b / (3 * np.pi)) or _close(r, s * b / (3 * np.pi)):
        return ["`r_needed` solves for r as if BV/TV grew like r: it grows like the area, r², so take the square root"]
    if _close(r, 2 * ref):
        return ["`r_needed` is the diameter: the radius is half of it"]
    return ["`r_needed` is not the radius with 3πr²/s² = 0.534 at s = 4.5 mm"]


@_exercise("0.2", 2, "radii_next (mm, shape (3,): the next radius of the 0.5 mm bar at 2000 µε, the 0.5 mm bar at "
           "1200 µε and the minimum-radius bar at 200 µε)", ("radii_next",))
def _ex_0_2(ns, values):
    got = _array("radii_next", ns["radii_next"], (3,))
    if not values:
        return []
    lim = PAPER.bar_radius
    radius, strain = np.array([0.5, 0.5, lim.minimum]), np.array([2000e-6, 1200e-6, 200e-6])
    ref = update_bar_radius(radius, strain, PAPER)
    if _close(got, ref):
        return []
    out = []
    if _close(got, update_bar_radius(radius, strain * 1e6, PAPER)) or np.all(got == lim.maximum):
        return ["`radii_next` sits at the maximum radius: the strains are 2000e-6 (a strain), not 2000 (µε)"]
    first = got[0]
    if _close(first, lim.snap([0.5 * 2000 / 1250])[0]) or _close(first, lim.snap([lim.snap([0.5])[0] * 1.6])[0]):
        out.append("the first bar grew by ε/εt = 1.6, as the area does: its radius grows by √1.6")
    elif not _on_section(first, lim) and abs(first - ref[0]) <= 2 * lim.step:
        out.append("the first bar's radius is not on a section: snap it to the nearest of the 256 sections")
    elif not _close(first, ref[0]):
        out.append("the first bar's radius is not √(2000/1250) times its section, snapped")
    if not _close(got[1], ref[1]):
        out.append("the second bar changed: 1200 µε lies in the lazy zone (1000–1500 µε), where nothing changes"
                   if not _close(got[1], 0.5 * np.sqrt(1200 / 1250), rtol=1e-2) else
                   "the second bar was scaled: 1200 µε lies in the lazy zone, where nothing changes")
    if not _close(got[2], ref[2]):
        out.append("the third bar stays at the minimum radius: at the minimum and below 250 µε a bar is removed, "
                   "it gets the near-zero radius (PAPER.bar_radius.near_zero)"
                   if _close(got[2], lim.minimum) else "the third bar is not the near-zero radius of a removed bar")
    return out


def neck_masks(model):
    """(bars, shells) of ``model`` whose midpoints lie in the femoral neck: within half a head radius of the
    neck centre along the neck axis, 1.2 head radii from the axis, outside the head."""
    L = model.landmarks
    nd, nc, hr = np.asarray(L["neck_direction"]), np.asarray(L["neck_centre"]), L["head_radius"]

    def inside(points):
        rel = points - nc
        return ((np.abs(rel @ nd) < 0.5 * hr) & (np.linalg.norm(np.cross(rel, nd), axis=1) < 1.2 * hr)
                & (np.linalg.norm(points - np.asarray(L["head_centre"]), axis=1) > hr))

    return inside(model.nodes[model.bars].mean(axis=1)), inside(model.nodes[model.shells].mean(axis=1))


def neck_bone(model, angle_deg, effective_only=True):
    """(trabecular, cortical) bone (mm³) in the neck of ``model`` adapted with the joint-contact forces turned
    by ``angle_deg`` about the y axis (the coronal plane), the muscle forces as they are."""
    c, s = np.cos(np.radians(angle_deg)), np.sin(np.radians(angle_deg))
    R = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    rows = np.isin(model.load_nodes, model.load_groups["joint_contact"])
    F = np.array(model.load_forces, dtype=float)
    F[rows] = F[rows] @ R.T
    st = model.structure()
    st.clear_loads()
    st.add_load(model.load_nodes, F)
    r = adapt(st, PAPER, progress=False)
    bars, shells = neck_masks(model)
    keep = bars & (r.effective if effective_only else True)
    return (float(np.sum((bar_area(r.bar_radius) * r.bar_length)[keep])),
            float(np.sum((r.shell_thickness * r.shell_area)[shells])))


@_exercise("7.3", 2, "neck_trabecular, neck_cortical (mm³, shape (2,): the quick femur's effective-bar and shell "
           "volume in the neck, Table 1's joint force as it is and turned by +40° in the coronal plane)",
           ("neck_trabecular", "neck_cortical"))
def _ex_7_3(ns, values):
    trab, cort = _array("neck_trabecular", ns["neck_trabecular"], (2,)), _array("neck_cortical", ns["neck_cortical"], (2,))
    if not values:
        return []
    model = ns.get("quick")
    if model is None or not hasattr(model, "load_groups"):
        raise AnswerError("Exercise 7.3: `quick` is not the chapter's quick femur: run the chapter from the top "
                          "(quick = models[QUICK_EDGE]) before the exercise")
    ref = np.array([neck_bone(model, a) for a in (0.0, 40.0)])
    # 1e-6: two adapted runs' sums over the same elements
    if _close(trab, ref[:, 0]) and _close(cort, ref[:, 1]):
        return []
    out = []
    if _close(trab[0], ref[0, 0]) and _close(cort[0], ref[0, 1]):
        minus = neck_bone(model, -40.0)
        if _close(trab[1], minus[0]) and _close(cort[1], minus[1]):
            return ["the turned joint force went the wrong way: +40° about y, R = [[cos, 0, sin], [0, 1, 0], "
                    "[−sin, 0, cos]], brings it nearly along the neck axis"]
    if not _close(trab, ref[:, 0]):
        every = np.array([neck_bone(model, a, effective_only=False)[0] for a in (0.0, 40.0)])
        out.append("`neck_trabecular` counts the removed bars too: sum over r.effective & neck bars"
                   if _close(trab, every) else
                   "`neck_trabecular` is not Σ πr²L of the effective bars whose midpoints lie in the neck")
    if not _close(cort, ref[:, 1]):
        out.append("`neck_cortical` is not Σ t·area of the shells whose midpoints lie in the neck")
    return out


# --- chapter 8: loads and supports ----------------------------------------------------------------

#: exercise 8.1's bar: its strain in walking and in sit-to-stand (strain), and their daily cycles
STRAINS_8_1, CYCLES_8_1 = np.array([[-900e-6], [1800e-6]]), np.array([6000.0, 50.0])


def _zone_name(name, value) -> str:
    zones = Mechanostat.ZONES
    if not isinstance(value, str) or value.strip().lower() not in zones:
        raise AnswerError(f"`{name}` should be the name of a zone, one of {', '.join(repr(z) for z in zones)}, "
                          f"not {value!r}")
    return value.strip().lower()


@_exercise("8.1", 2, "stimulus_max, stimulus_daily (the bar's stimulus, a strain with its sign, under \"max\" and "
           "under \"daily\" with m = 4), zone_max, zone_daily (the zone each falls in: 'dead', 'resorption', "
           "'lazy' or 'apposition')", ("stimulus_max", "stimulus_daily", "zone_max", "zone_daily"))
def _ex_8_1(ns, values):
    from ...method.stimulus import combine_strains

    mx, daily = _array("stimulus_max", ns["stimulus_max"], ()), _array("stimulus_daily", ns["stimulus_daily"], ())
    z_max, z_daily = _zone_name("zone_max", ns["zone_max"]), _zone_name("zone_daily", ns["zone_daily"])
    if not values:
        return []
    e, n = STRAINS_8_1, CYCLES_8_1
    ref_max = combine_strains(e, "max")[0]
    ref_daily = combine_strains(e, "daily", cycles=n)[0]
    m = PAPER.mechanostat
    ref_z_max, ref_z_daily = (m.ZONES[int(m.zone([v])[0])] for v in (ref_max, ref_daily))
    out = []
    for name, got, ref in (("stimulus_max", mx, ref_max), ("stimulus_daily", daily, ref_daily)):
        if _close(got, ref):
            continue
        if _close(np.abs(got), abs(ref) * 1e6, rtol=1e-2):        # 1 %: a number read off a print in µε
            out.append(f"`{name}` is in µε: give it as a strain, as combine_strains returns it"
                       + ("" if np.sign(got) == np.sign(ref) else ", with its sign"))
        elif _close(got, -ref):
            out.append(f"`{name}` has the wrong sign: the stimulus keeps the sign of the case that "
                       + ("has the largest magnitude, sit-to-stand (tension)" if name == "stimulus_max"
                          else "contributes most, walking (compression)"))
        elif name == "stimulus_max" and _close(np.abs(got), 900e-6):
            out.append("`stimulus_max` is the walking strain: \"max\" takes the strain of largest magnitude")
        elif name == "stimulus_daily" and _close(np.abs(got), np.abs(combine_strains(e, "daily", cycles=n[::-1])[0])):
            out.append("`stimulus_daily` gives sit-to-stand the 6,000 cycles: walking has 6,000 a day, "
                       "the chair rises 50")
        elif name == "stimulus_daily" and _close(np.abs(got), np.abs(combine_strains(e, "daily", cycles=n,
                                                                                       exponent=1.0)[0])):
            out.append("`stimulus_daily` is the plain cycle-weighted mean (m = 1): the daily stimulus uses m = 4")
        elif name == "stimulus_daily" and _close(np.abs(got), np.abs(combine_strains(e, "daily",
                                                                                       cycles=[1.0, 1.0])[0])):
            out.append("`stimulus_daily` weighs both cases alike: weigh each by its cycles per day")
        else:
            out.append(f"`{name}` is not lc.combine_strains of the two strains"
                       + (" with cycles=[6000, 50]" if name == "stimulus_daily" else ""))
    lo, hi = (round(v * 1e6) for v in m.lazy_zone)
    for name, got, ref, stim in (("zone_max", z_max, ref_z_max, ref_max), ("zone_daily", z_daily, ref_z_daily,
                                                                             ref_daily)):
        if got != ref:
            out.append(f"`{name}` is not the zone of {abs(stim) * 1e6:,.0f} µε: the zone reads |ε| against the "
                       f"lazy zone {lo:,}–{hi:,} µε and the resorption strain "
                       f"{m.resorption_strain * 1e6:,.0f} µε (Mechanostat.zone)")
    return out


#: exercise 8.2's contact half-angles (degrees)
HALF_ANGLES_8_2 = (20.0, 40.0, 60.0, 80.0)


def _head_model(key, ns):
    model = ns.get("model")
    if model is None or not all(hasattr(model, a) for a in ("nodes", "shells", "landmarks")):
        raise AnswerError(f"Exercise {key}: `model` is not the chapter's femur model: run the chapter from the top "
                          "(model = build_femur(quick=True)) before the exercise")
    return model


def spread_contact(model, angles=HALF_ANGLES_8_2):
    """(nodes, largest nodal force in N) of the stance hip force spread by the cosine law at each half-angle."""
    from ...femur import loadcases as lc

    F = lc.activity("stance").hip_contact
    got = [lc.head_contact(model, F, "distributed", half_angle=a) for a in angles]
    return (np.array([len(ids) for ids, _ in got]), np.array([np.linalg.norm(f, axis=1).max() for _, f in got]),
            np.array([np.abs(f).max() for _, f in got]))


@_exercise("8.2", 2, "nodes_by_angle (the head nodes carrying the stance hip force, shape (4,): half-angles "
           "20°, 40°, 60°, 80°), largest_by_angle (N, shape (4,): the largest nodal force at each)",
           ("nodes_by_angle", "largest_by_angle"))
def _ex_8_2(ns, values):
    from ...femur import loadcases as lc
    from ...femur.loadcases import BODY_WEIGHT, POINT_CONTACT_NODES

    k = len(HALF_ANGLES_8_2)
    count, largest = _array("nodes_by_angle", ns["nodes_by_angle"], (k,)), _array("largest_by_angle",
                                                                               ns["largest_by_angle"], (k,))
    if not values:
        return []
    ref_n, ref_f, component = spread_contact(_head_model("8.2", ns))
    out = []
    if np.array_equal(count, ref_n):
        pass
    elif np.all(count == POINT_CONTACT_NODES):
        out.append("`nodes_by_angle` is the paper's point contact, 7 nodes: spread the force with "
                   "lc.head_contact(model, F, \"distributed\", half_angle=angle)")
    elif np.array_equal(count, ref_n[::-1]):
        out.append("`nodes_by_angle` is in reverse: give the half-angles 20°, 40°, 60°, 80° in that order")
    else:
        out.append("`nodes_by_angle` is not the number of node ids head_contact returns at each half-angle")
    if _close(largest, ref_f):
        pass
    elif _close(largest, ref_f / BODY_WEIGHT) or _close(largest, 100 * ref_f / BODY_WEIGHT):
        out.append("`largest_by_angle` is in body weights: give the nodal force in N")
    elif _close(largest, component):
        out.append("`largest_by_angle` is the largest component: take the length of each nodal force, "
                   "np.linalg.norm(f, axis=1)")
    elif _close(largest, ref_f[::-1]):
        out.append("`largest_by_angle` is in reverse: give the half-angles 20°, 40°, 60°, 80° in that order")
    elif _close(largest * ref_n, np.full(k, np.linalg.norm(lc.activity("stance").hip_contact))):
        out.append("`largest_by_angle` is the mean share |F|/n: the cosine law gives the nodes near the pole more")
    else:
        out.append("`largest_by_angle` is not the largest |f| of the distributed contact at each half-angle")
    return out


@_exercise("8.3", 2, "reactions_no_knee (N, shape (3,): the sum of the 3-2-1 support's reaction forces, stance "
           "without the knee load)", ("reactions_no_knee",))
def _ex_8_3(ns, values):
    from ...femur import loadcases as lc

    got = _array("reactions_no_knee", ns["reactions_no_knee"], (3,))
    if not values:
        return []
    stance = lc.activity("stance")
    ref = -stance.total()                         # equilibrium: the supports balance every applied force
    if _close(got, ref, rtol=1e-6):
        return []
    size = np.linalg.norm(ref)
    if _close(got, -ref, rtol=1e-6):
        return ["`reactions_no_knee` has the sign of the loads: the reactions balance them, their sum is minus "
                "the resultant of the case"]
    if np.linalg.norm(got) < 1e-3 * size:
        return ["`reactions_no_knee` is near zero, the balanced load set: leave the knee load out "
                "(lc.case_loads(model, [stance], supports=\"fixed\"), solved on lc.structure(model, \"free\"))"]
    if _close(got, ref / lc.BODY_WEIGHT, rtol=1e-6) or _close(got, 100 * ref / lc.BODY_WEIGHT, rtol=1e-6):
        return ["`reactions_no_knee` is in body weights: give the forces in N"]
    if _close(got, -stance.hip_contact, rtol=1e-6):
        return ["`reactions_no_knee` balances the hip force alone: the supports carry the muscle forces too"]
    return ["`reactions_no_knee` is not r.reactions[:, :3].sum(axis=0) of the stance case without the knee load"]


# --- chapter 9: beams -------------------------------------------------------------------------------

#: exercise 9.1's trabecula: E (MPa), tip load P (N), length L (mm), radius r0 (mm), target (strain)
TRABECULA = dict(E=E_BONE, P=0.01, L=4.0, r0=0.1, target=1250e-6)


def cantilever_strain(radius, E=TRABECULA["E"], P=TRABECULA["P"], L=TRABECULA["L"]) -> float:
    """The largest surface strain of a built-in beam of ``radius`` (mm) under a tip load P across its axis."""
    s = Structure(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, L]]))
    s.add_beams([[0, 1]], radius=radius, E=E)
    s.fix([0])
    s.add_load([1], [P, 0.0, 0.0])
    return float(s.solve().beam_strain[0])


@_exercise("9.1", 2, "strain_bar, strain_beam (strain: the largest surface strain at r = 0.1 mm as a bar sees it "
           "and as a beam sees it), r_needed (mm: the radius whose beam surface strain is 1250 µε)",
           ("strain_bar", "strain_beam", "r_needed"))
def _ex_9_1(ns, values):
    bar, beam, r = (_array(n, ns[n], ()) for n in ("strain_bar", "strain_beam", "r_needed"))
    if not values:
        return []
    t = TRABECULA
    ref = cantilever_strain(t["r0"])
    # the surface strain falls as 1/r³ (ε = 4PL/(Eπr³)), so the radius for the target is the cube root
    ref_r = t["r0"] * (ref / t["target"]) ** (1 / 3)
    out = []
    if abs(bar) > 1e-9 * ref:
        out.append("`strain_bar` is not 0: a bar carries no load across its axis, so its axial strain is zero"
                   + (" (P/(EA) is the strain of an axial load)" if _close(bar, t["P"] / (t["E"] * bar_area(t["r0"])))
                      else ""))
    if _close(beam, ref):
        pass
    elif _close(beam, ref * 1e6):
        out.append("`strain_beam` is in µε: give it as a strain")
    elif _close(beam, ref / 2):
        out.append("`strain_beam` is half the beam's: the root moment is PL, not PL/2, and I = πr⁴/4, not the "
                   "polar πr⁴/2")
    elif _close(beam, 2 * ref):
        out.append("`strain_beam` is twice the beam's: the surface lies at the radius r from the axis, not at "
                   "the diameter")
    else:
        out.append("`strain_beam` is not M r/(EI) with M = PL at the built-in end and I = πr⁴/4")
    if _close(r, ref_r):
        pass
    elif _close(r, t["r0"] * np.sqrt(ref / t["target"])):
        out.append("`r_needed` scales the radius by the square root: the surface strain falls as 1/r³, so take "
                   "the cube root")
    elif _close(r, 2 * ref_r):
        out.append("`r_needed` is the diameter: give the radius")
    elif _close(r, t["r0"] * (ref / (t["target"] * 1e6)) ** (1 / 3)):
        out.append("`r_needed` uses the target in µε: the target strain is 1250e-6")
    else:
        out.append("`r_needed` is not (4PL/(Eπ εt))^(1/3)")
    return out


@_exercise("9.2", 2, "zero_modes (the number of zero eigenvalues of beam3e's 12 × 12 stiffness), "
           "rigid_rotation(theta, xa, xb) (a function: the 12 nodal displacements and rotations of the beam "
           "from xa to xb turned rigidly by the small rotation theta, rad)", ("zero_modes", "rigid_rotation"))
def _ex_9_2(ns, values):
    from ...fe import beams as B

    n0, f = _array("zero_modes", ns["zero_modes"], ()), ns["rigid_rotation"]
    if not callable(f):
        return ["`rigid_rotation` should be a function rigid_rotation(theta, xa, xb)"]
    rng = np.random.default_rng(92)
    cases = [(rng.normal(size=3) * 1e-3, rng.normal(size=3) * 5, rng.normal(size=3) * 5) for _ in range(3)]
    out = []
    for theta, xa, xb in cases:
        try:
            u = _array("rigid_rotation(theta, xa, xb)", f(theta.copy(), xa.copy(), xb.copy()), (12,))
        except AnswerError as err:
            return [str(err)]
        except Exception as exc:
            return [f"`rigid_rotation` raised {type(exc).__name__}: {exc}"]
        if not values:
            return []
        # a rigid rotation by θ: both nodes turn by θ, and the nodes' displacements differ by θ × (xb − xa)
        rigid = _close(u[3:6], theta) and _close(u[9:], theta) and _close(u[6:9] - u[:3], np.cross(theta, xb - xa))
        if rigid:
            continue
        if _close(u[6:9] - u[:3], np.cross(xb - xa, theta)):
            out.append("`rigid_rotation` has the cross product the wrong way round: u = θ × x")
        elif not np.any(u[3:6]) and not np.any(u[9:]):
            out.append("`rigid_rotation` leaves the nodal rotations at zero: in a rigid rotation every node "
                       "turns by θ too")
        elif _close(u[6:], np.tile(theta, 2)):
            out.append("`rigid_rotation` orders the DOFs wrongly: node by node, (u_a, θ_a, u_b, θ_b)")
        else:
            out.append("`rigid_rotation` is not rigid: K u is not zero; u(x) = a + θ × x, with θ at both nodes")
        break
    if not values:
        return []
    sec = B.circle_section(0.3)
    w = np.linalg.eigvalsh(B.beam3e(np.zeros(3), np.array([1.0, 2.0, 2.0]), E_BONE, E_BONE / 2.6, sec["A"],
                                    sec["I"], sec["I"], sec["J"]))
    ref = int(np.sum(np.abs(w) < 1e-10 * w.max()))
    if n0 == ref:
        pass
    elif n0 == 3:
        out.append("`zero_modes` counts the three translations only: the three small rotations strain nothing too")
    elif n0 == 0:
        out.append("`zero_modes` is 0: eigvalsh never returns exact zeros, count the eigenvalues below 1e-10 of "
                   "the largest")
    else:
        out.append("`zero_modes` is not the number of eigenvalues of beam3e below 1e-10 of the largest")
    return out


# --- chapter 10: many femurs ----------------------------------------------------------------------

#: exercise 10.1's levels of the lazy zone's low end (strain)
LAZY_LOWS_10_1 = (900e-6, 1000e-6, 1100e-6)


@_exercise("10.1", 2, "study_lazy (the study as a dict: the quick femur, lazy_zone_low at 900, 1000 and 1100 µε, "
           "collecting effective_bars), runs_lazy (its number of runs), low_end_limit (strain: the value the "
           "lazy zone's low end must stay below)", ("study_lazy", "runs_lazy", "low_end_limit"))
def _ex_10_1(ns, values):
    from ...pipeline.study import StudyError, parse_study

    d = ns["study_lazy"]
    runs, limit = _array("runs_lazy", ns["runs_lazy"], ()), _array("low_end_limit", ns["low_end_limit"], ())
    if not isinstance(d, Mapping):
        return ["`study_lazy` should be a dict with the tables base, factors and outputs"]
    if not values:
        return []
    out = []
    try:
        study = parse_study(dict(d), source="study_lazy")
    except StudyError as err:
        factors = d.get("factors")
        low = factors.get("lazy_zone_low", [0.0]) if isinstance(factors, Mapping) else [0.0]
        try:
            micro = bool(np.any(np.asarray(low, dtype=float) > 1))
        except (TypeError, ValueError):
            micro = False
        if micro:
            out.append("`study_lazy` gives the zone in µε: the study takes strains, 900e-6, not 900")
        else:
            out.append(f"`study_lazy` is refused by parse_study: {err}")
        study = None
    except Exception as exc:                     # a dict parse_study cannot read at all
        out.append(f"`study_lazy` is not a study parse_study can read ({type(exc).__name__}: {exc}): give the "
                   "tables base, factors and outputs as dicts")
        study = None
    if study is not None:
        low = study.factors.get("lazy_zone_low")
        if low is None or not _close(np.sort(np.asarray(low, float)), np.array(LAZY_LOWS_10_1)):
            out.append("`study_lazy` does not vary lazy_zone_low over 900e-6, 1000e-6 and 1100e-6 alone")
        elif len(study.factors) != 1:
            out.append("`study_lazy` varies other factors too: only lazy_zone_low")
        if not study.base.get("quick"):
            out.append("`study_lazy` is not on the quick femur: base = {\"quick\": True}")
        if "effective_bars" not in study.outputs:
            out.append("`study_lazy` does not collect effective_bars")
    ref_runs = len(parse_study({"base": {"quick": True}, "factors": {"lazy_zone_low": list(LAZY_LOWS_10_1)},
                                "outputs": {"collect": ["effective_bars"]}}).runs)
    if runs != ref_runs:
        out.append("`runs_lazy` is not len(parse_study(study_lazy).runs): one factor at three values")
    target, high = PAPER.mechanostat.target_strain, PAPER.mechanostat.lazy_zone[1]
    if _close(limit, target):
        pass
    elif _close(limit, target * 1e6):
        out.append("`low_end_limit` is in µε: give it as a strain")
    elif _close(limit, high):
        out.append("`low_end_limit` is the zone's high end: the low end must stay below the target strain, "
                   "which must lie inside the lazy zone")
    else:
        out.append("`low_end_limit` is not the strain the refusal of 1300e-6 names: the target must lie inside "
                   "the lazy zone")
    return out


def _study_rows(key, ns):
    rows = ns.get("rows")
    if not isinstance(rows, (list, tuple)) or not rows or not isinstance(rows[0], Mapping):
        raise AnswerError(f"Exercise {key}: `rows` is not the chapter's study table: run the chapter from the top "
                          "(rows = read_table(OUT / \"table.csv\")) before the exercise")
    return rows


#: the factors of the chapter's study, in the order of its sensitivity table
STUDY_FACTORS = ("mode_1", "target_strain")


@_exercise("10.2", 2, "beta_by_hand (shape (2,): the standardised regression coefficients of "
           "trabecular_volume_mm3 on mode_1 and target_strain, in that order)", ("beta_by_hand",))
def _ex_10_2(ns, values):
    from ...pipeline.study import standardised_regression

    beta = _array("beta_by_hand", ns["beta_by_hand"], (2,))
    if not values:
        return []
    rows, output = _study_rows("10.2", ns), "trabecular_volume_mm3"
    src = {s["factor"]: s["src"] for s in standardised_regression(rows, list(STUDY_FACTORS), [output])}
    if set(src) != set(STUDY_FACTORS):
        raise AnswerError("Exercise 10.2: `rows` holds too few finished runs to rank both factors: run the "
                          "chapter's study to the end before the exercise")
    ref = np.array([src[f] for f in STUDY_FACTORS])
    if _close(beta, ref):
        return []
    done = [r for r in rows if r.get("state") == "done"]
    X = np.array([[float(r[f]) for f in STUDY_FACTORS] for r in done])
    y = np.array([float(r[output]) for r in done])
    zx = (X - X.mean(0)) / X.std(0)
    if _close(beta, ref[::-1]):
        return ["`beta_by_hand` is in the wrong order: mode_1 first, then target_strain"]
    if _close(beta, np.linalg.lstsq(zx, y - y.mean(), rcond=None)[0]):
        return ["`beta_by_hand` standardises the factors only: divide the output by its SD too"]
    raw = np.linalg.lstsq(np.column_stack([X, np.ones(len(X))]), y, rcond=None)[0][:2]
    if _close(beta, raw) or _close(beta, np.linalg.lstsq(X, y, rcond=None)[0]):
        return ["`beta_by_hand` is the regression on the raw columns: standardise each column, (v − mean)/SD"]
    return ["`beta_by_hand` is not np.linalg.lstsq of the standardised output on the standardised factors"]


@_exercise("10.3", 2, "volume_change_pct (%: the change of the mean trabecular volume from mode 1 at −2 SD to "
           "+2 SD), larger_angle_level (the mode-1 level, −2.0 or 2.0, whose femur has the larger neck-shaft angle)",
           ("volume_change_pct", "larger_angle_level"))
def _ex_10_3(ns, values):
    change, level = _array("volume_change_pct", ns["volume_change_pct"], ()), _array(
        "larger_angle_level", ns["larger_angle_level"], ())
    if not values:
        return []
    rows = _study_rows("10.3", ns)

    def mean(key, lv):
        return np.mean([float(r[key]) for r in rows if float(r["mode_1"]) == lv])

    v_lo, v_hi = mean("trabecular_volume_mm3", -2.0), mean("trabecular_volume_mm3", 2.0)
    ref = 100 * (v_hi / v_lo - 1)
    out = []
    if _close(change, ref):
        pass
    elif _close(change, ref / 100):
        out.append("`volume_change_pct` is a fraction: give it in per cent")
    elif _close(change, 100 * (v_lo / v_hi - 1)):
        out.append("`volume_change_pct` goes from +2 SD to −2 SD: divide the mean at +2 SD by the mean at −2 SD")
    elif _close(change, 100 * v_hi / v_lo):
        out.append("`volume_change_pct` is the ratio in per cent, not the change: subtract 1 before the 100")
    else:
        out.append("`volume_change_pct` is not 100·(mean at +2 SD / mean at −2 SD − 1) of trabecular_volume_mm3, "
                   "averaged over the target strains")
    ref_level = 2.0 if mean("neck_shaft_angle", 2.0) > mean("neck_shaft_angle", -2.0) else -2.0
    if level != ref_level:
        out.append("`larger_angle_level` is not the level whose rows have the larger mean neck_shaft_angle")
    return out


# --- chapter 11: the femur after a hip replacement ---------------------------------------------------

#: the shaft tube of chapter 11's first section: E (MPa), the cortical tube's and the stem's areas (mm²)
SHAFT_TUBE = dict(E_bone=E_BONE, A_bone=np.pi * (14.0**2 - 8.0**2), A_stem=np.pi * 6.0**2)


@_exercise("11.1", 2, "E_80 (MPa: the stem modulus that leaves the bone of the shaft tube 80 % of the load)",
           ("E_80",))
def _ex_11_1(ns, values):
    from scipy.optimize import brentq

    from ...results.shielding import bone_share

    got = _array("E_80", ns["E_80"], ())
    if not values:
        return []
    Eb, Ab, As = SHAFT_TUBE["E_bone"], SHAFT_TUBE["A_bone"], SHAFT_TUBE["A_stem"]

    def modulus(share):
        return brentq(lambda E: bone_share(Eb * Ab, E * As) - share, 1.0, 1e8, xtol=1e-9, rtol=1e-14)

    ref = modulus(0.8)
    if _close(got, ref):
        return []
    if _close(got, modulus(0.2)):
        return ["`E_80` leaves the stem 80 % of the load: the bone keeps k_b/(k_b + k_s) = 0.8"]
    if _close(got, ref / 1000):
        return ["`E_80` is in GPa: give it in MPa, as E_bone is"]
    if _close(got, 0.25 * Eb * As / Ab):
        return ["`E_80` has the areas upside down: E_s = 0.25 E_b A_b/A_s"]
    if _close(got, 0.25 * Eb):
        return ["`E_80` leaves out the areas: the springs' stiffnesses are E·A/L, and the stem is thinner"]
    return ["`E_80` is not the modulus at which bone_share(E_bone·A_bone, E·A_stem) is 0.8"]


#: the Gruen zones of each side: lateral (towards the greater trochanter) and medial (with the calcar)
LATERAL, MEDIAL = (1, 2, 3), (5, 6, 7)


@_exercise("11.2", 2, "loss_lateral, loss_medial (mm³: intact minus operated bone of zones 1–3 and of zones 5–7, "
           "positive for a loss), change_lateral_pct, change_medial_pct (%: 100·(operated − intact)/intact of "
           "each side)", ("loss_lateral", "loss_medial", "change_lateral_pct", "change_medial_pct"))
def _ex_11_2(ns, values):
    names = EXERCISES["11.2"].names
    got = {n: _array(n, ns[n], ()) for n in names}
    if not values:
        return []
    table = ns.get("table")
    if not isinstance(table, Mapping) or not all(z in table for z in LATERAL + MEDIAL):
        raise AnswerError("Exercise 11.2: `table` is not the chapter's Gruen-zone table: run the chapter from the "
                          "top (table = run[\"table\"]) before the exercise")

    def side(zones, part="total"):
        i = sum(table[z][part]["intact"] for z in zones)
        return i, sum(table[z][part]["operated"] for z in zones)

    out = []
    for name, zones, other in (("lateral", LATERAL, MEDIAL), ("medial", MEDIAL, LATERAL)):
        i, o = side(zones)
        loss, pct = got[f"loss_{name}"], got[f"change_{name}_pct"]
        if _close(loss, i - o):
            pass
        elif _close(loss, o - i):
            out.append(f"`loss_{name}` has the wrong sign: a loss is intact minus operated, a positive number")
        elif _close(loss, np.subtract(*side(other))):
            out.append(f"`loss_{name}` is the other side's: zones 1–3 are lateral, 5–7 medial (zone 7 the calcar)")
        elif _close(loss, np.subtract(*side(zones, "trabecular"))) or _close(loss, np.subtract(*side(zones,
                                                                                                       "cortical"))):
            out.append(f"`loss_{name}` counts one kind of bone: add trabecular and cortical, the 'total' column")
        else:
            out.append(f"`loss_{name}` is not Σ intact − Σ operated of the 'total' bone in zones "
                       f"{zones[0]}–{zones[-1]}")
        ref = 100 * (o - i) / i
        if _close(pct, ref):
            pass
        elif _close(pct, -ref):
            out.append(f"`change_{name}_pct` has the wrong sign: a change is operated minus intact, negative "
                       "for a loss")
        elif _close(pct, ref / 100):
            out.append(f"`change_{name}_pct` is a fraction: give it in per cent")
        elif _close(np.abs(pct), np.abs(100 * (o - i) / o)):
            out.append(f"`change_{name}_pct` divides by the operated bone: a change is a share of the bone that "
                       "was there, the intact")
        elif _close(pct, 100 * np.subtract(*side(other)[::-1]) / side(other)[0]):
            out.append(f"`change_{name}_pct` is the other side's: zones 1–3 are lateral, 5–7 medial")
        else:
            out.append(f"`change_{name}_pct` is not 100·(operated − intact)/intact of zones "
                       f"{zones[0]}–{zones[-1]}")
    return out


#: The graded exercises by key, in the order of the chapters (read-only)
EXERCISES: Mapping[str, Exercise] = MappingProxyType(dict(sorted(
    ((f.exercise.key, f.exercise) for f in list(globals().values()) if isinstance(getattr(f, "exercise", None), Exercise)),
    key=lambda item: tuple(int(part) for part in item[0].split(".")))))
