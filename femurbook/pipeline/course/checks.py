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
from typing import Callable

import numpy as np

from ...errors import FemurbookError, MechanismError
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


EXERCISES: dict[str, Exercise] = {}


def _exercise(key, points, answer, names):
    def register(function):
        EXERCISES[key] = Exercise(key, points, answer, tuple(names), function)
        return function
    return register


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
TRUSS = dict(L=100.0, theta=np.radians(45.0), P=1000.0, E=18000.0, A=3.0)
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
    bars = [(rng.normal(size=3) * 20, rng.normal(size=3) * 20, 18000.0, float(a)) for a in (0.03, 3.0, 1.2)]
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


def bent_strip(t0, C=1e-3, E=18000.0, b=10.0) -> Structure:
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
    t_star = np.sqrt(1e-3 / TARGET)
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
            k = _array("cst_k(xy, t, E, nu)", cst_k(xy.copy(), t, 18000.0, 0.3), (6, 6))
        except AnswerError as err:
            return [str(err)]
        except Exception as exc:
            return [f"`cst_k` raised {type(exc).__name__}: {exc}"]
        if not values:
            return []
        ref = shells.cst_membrane(xy, t=t, E=18000.0, nu=0.3)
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
            t = t * (end_loaded_strip(t, E=18000.0)[0] / TARGET) ** exponent
            t = PAPER.shell_thickness.snap([t])[0] if snap else t
            out.append(t)
        return np.array(out)

    out, e0 = [], end_loaded_strip(0.5, E=18000.0)[0]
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
    else:
        dropped = np.sum(np.any(np.isin(model.bars, model.surface_nodes), axis=1))
        out.append("`bars_lost` counts the model's bars that touch the surface"
                   if lost == dropped else "`bars_lost` is not the difference in bar count")
        if lost == dropped:
            out[-1] += (": the internal nodes pick their 16 nearest neighbours among themselves, a new network "
                        "(knn_bars(model.nodes[interior], 16)), not the old one with surface bars dropped")
    if kept != np.isin(jcf, internal.ravel()).sum():
        out.append("`joint_nodes_with_bar` is not the count of model.load_groups['joint_contact'] nodes in the "
                   "internal network: the joint force acts on surface nodes")
    return out
