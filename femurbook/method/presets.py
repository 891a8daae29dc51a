"""Named sets of adaptation parameters from the literature, each setting with where it was read.

``phillips2015`` is the method as Phillips, Villette & Modenese (2015, "A musculoskeletal and
finite element modelling framework ...", International Biomechanics 2:43-61, open access) run it:
the same bars, shells and mechanostat as the paper this package follows, with

* the bar sections spaced equally in cross-sectional **area**, 255 of them between radii 0.1 and
  2 mm, and a 256th, near-zero one of 1 µm for removed bars (p. 51), where the paper spaces 256
  sections equally in radius;
* shells from 0.1 to **8 mm** in 256 sections (p. 51), where the paper goes to 10 mm;
* a **damped shell update**, T(i+1) = T(i)/2·(1 + |ε|/ε(target)) (their Equation 5, p. 50): each
  shell moves half-way to the linear rule's thickness, "to avoid oscillation of the predicted
  thickness values ... during the initial iterations" (p. 51); the bars keep the linear rule
  (Equation 4).

Everything else they state equals the package's defaults (:data:`PHILLIPS_2015_SETTINGS` lists
each with its page). What the paper does not state or what could not be read is in
:data:`PHILLIPS_2015_UNREAD`: above all its loads (a musculoskeletal model of one volunteer, not
tabulated), its load applicators and fixators, and its convergence test. Page numbers are the
journal's (pp. 43-61), read from the open PDF in modenaxe/MuscleForceDirection, doc/papers/.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..errors import ParameterError
from ..fe.material import E_BONE, NU_BONE
from .mechanostat import PAPER, AdaptationParameters
from .sections import SizeLimits

__all__ = ["Preset", "PRESETS", "preset", "parameters", "PHILLIPS_2015_SETTINGS", "PHILLIPS_2015_UNREAD"]


@dataclass(frozen=True)
class Preset:
    """A named parameter set: ``params``, the ``citation``, each setting as (name, value, where it
    was read, against the package's default) and what was not stated or could not be read."""

    name: str
    citation: str
    params: AdaptationParameters
    settings: tuple
    unread: tuple

    def describe(self) -> str:
        """The preset as text: one line per setting, then what could not be read."""
        lines = [f"{self.name}: {self.citation}"]
        lines += [f"  {n}: {v} ({where}; {diff})" for n, v, where, diff in self.settings]
        lines += ["  not stated or not read: " + u for u in self.unread]
        return "\n".join(lines)


_SAME = "as the package's default"

#: (setting, value, where in Phillips, Villette & Modenese 2015, against the package's default)
PHILLIPS_2015_SETTINGS = (
    ("bar radius limits", "0.1-2 mm", "p. 51", _SAME),
    ("bar sections", "255 equally spaced in cross-sectional area, plus a 256th near-zero section", "p. 51",
     "the package: 256 equally spaced in radius, plus the near-zero one"),
    ("near-zero bar radius", "1 µm (0.001 mm)", "p. 51, Equation 6", _SAME),
    ("removal", "a bar at the minimum area with |ε| <= 250 µε goes to the near-zero section", "p. 51, Equation 6",
     _SAME + " (the package removes at |ε| < 250 µε: an exact tie only)"),
    ("regeneration", "a near-zero bar with |ε| >= 2,500,000 µε returns at the minimum area, a value 'decided "
     "based on the ratio of cross-sectional areas'", "p. 51, Equation 7",
     _SAME + " (derived: 250 µε x (0.1/0.001)^2 = 2.5; the package regrows at |ε| > 2.5: an exact tie only)"),
    ("shell thickness limits", "0.1-8 mm, 256 sections, equally spaced", "p. 51 (Stephenson & Seedhom 1999; "
     "Treece et al. 2010)", "the package: 0.1-10 mm"),
    ("bar update", "A(i+1) = A(i)·|ε|/ε(target) outside the lazy zone", "p. 50, Equation 4", _SAME),
    ("shell update", "T(i+1) = T(i)/2·(1 + |ε|/ε(target)) outside the lazy zone", "p. 50, Equation 5; reason p. 51",
     "the package: T(i+1) = T(i)·|ε|/ε(target); here shell_relaxation = 0.5"),
    ("strain zones", "dead 0-250 µε, resorption 250-1000 µε, lazy 1000-1500 µε, apposition above 1500 µε",
     "p. 50, Equation 3 (Frost 2003; Phillips 2012)", _SAME),
    ("target strain", "1250 µε, the centre of the lazy zone", "p. 50", _SAME),
    ("stimulus", "largest |axial strain| of a bar, largest |principal strain| of a shell's top and bottom "
     "surfaces, over all load cases", "p. 50, Equations 1 and 2", _SAME + " (stimulus 'max')"),
    ("initial sizes", "radius 0.1 mm, thickness 0.1 mm", "p. 47", _SAME),
    ("material", f"E = {E_BONE:g} MPa, ν = {NU_BONE:g}, every element", "p. 47 (Turner et al. 1999)", _SAME),
    ("bars", "every internal node joined to its sixteen nearest neighbours", "p. 47",
     _SAME + " (the same words as the paper's; the package's reading joins every node, book chapter 4)"),
)

#: what Phillips, Villette & Modenese 2015 do not state, or what could not be read from it
PHILLIPS_2015_UNREAD = (
    "the convergence test and the iteration limit: only 'until convergence was achieved' (p. 50); the "
    "package's test (99 % of bars and of shells unchanged, effective bar count within 0.1 %) is kept",
    "the loads: frames of a musculoskeletal model (OpenSim) of one volunteer (male, 26 years, 74 kg) in walking, "
    "stair ascent and descent, sit-to-stand and stand-to-sit (pp. 45-49, Figure 5), selected by an integration "
    "limit error of 1 %; the forces are not tabulated. The preset keeps the package's loads; the nearest are "
    "`--loads walking` for their single load case (the frame of the largest hip contact force in walking) and "
    "`--loads walking,stairs,sit_to_stand` for their full regime (without stair descent and stand-to-sit)",
    "the load applicators (four layers of 1 mm wedges, cartilage E = 10 MPa) and the fixators at hip and knee "
    "(trusses of radius 2.5 mm, E = 1000 MPa; six restrained DOF), pp. 47-49: not modelled; the nearest is "
    "`--supports free` (a 3-2-1 support)",
    "the femur: a fourth-generation Sawbones composite femur (#3403), 113,103 tetrahedra of mean edge 3.9 mm, "
    "10,410 shells and 218,703 bars, connectivity 16-42, mean 21.30 (pp. 46-47); the preset does not set the "
    "mesh (`--edge`) and the package's femur is the LLP26 mean femur",
    "Equation 3's zone values φ: the minus signs are lost in the PDF's text layer; read as -1 (dead zone, "
    "resorption), 0 (lazy zone) and +1 (apposition) from the zones' names and Equation 4",
)

PHILLIPS_2015 = Preset(
    name="phillips2015",
    citation="Phillips, Villette & Modenese 2015, International Biomechanics 2:43-61",
    params=PAPER.replace(
        bar_radius=SizeLimits(0.1, 2.0, 255, near_zero=0.001, spacing="area"),
        shell_thickness=SizeLimits(0.1, 8.0, 256),
        shell_relaxation=0.5,
    ),
    settings=PHILLIPS_2015_SETTINGS,
    unread=PHILLIPS_2015_UNREAD,
)

#: every preset by name
PRESETS = {p.name: p for p in (PHILLIPS_2015,)}


def preset(name: str) -> Preset:
    """The preset called ``name`` (:data:`PRESETS`); a ``ParameterError`` naming the choices otherwise."""
    try:
        return PRESETS[name]
    except (KeyError, TypeError):
        raise ParameterError(f"unknown preset {name!r}; choose from {', '.join(PRESETS)}") from None


def parameters(name: str) -> AdaptationParameters:
    """The adaptation parameters of the preset ``name``."""
    return preset(name).params
