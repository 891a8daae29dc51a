"""The options of a run, defined once: name, default, choices, help, and where each is used.

``femurbook run``'s flags (:mod:`femurbook.cli`), :func:`femurbook.pipeline.run.run_femur`'s
record of a run (``run.json``, which ``--resume`` reads back), the factors a study may vary
(:mod:`femurbook.pipeline.study.catalogue`) and the study runner's call of ``run_femur`` are
all derived from :data:`OPTIONS`. An option added here is a flag, a recorded option and (with
``study=True``) a study factor at once.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..errors import FemurbookError
from ..femur.model import QUICK_EDGE
from ..method.mechanostat import PAPER


@dataclass(frozen=True)
class RunOption:
    """One option of a run.

    ``default``: the value of a run that does not give it (the paper's run); ``choices``: the
    values allowed, or None; ``kind``: the Python type of a value (``bool`` for a switch);
    ``recorded``: kept in ``run.json`` and taken from there by ``--resume``; ``study``: a factor
    a study file may vary (a categorical one when it has ``choices``).
    """

    name: str
    default: object
    help: str
    kind: type = str
    choices: tuple | None = None
    metavar: str | None = None
    recorded: bool = True
    study: bool = False

    @property
    def flag(self) -> str:
        """The command-line flag, e.g. ``--body-weight``."""
        return "--" + self.name.replace("_", "-")

    def check(self, value):
        """``value`` if the option accepts it (None: not given); else a one-line error naming the choices."""
        if value is None or self.choices is None or value in self.choices:
            return value
        raise FemurbookError(f"{self.flag} must be one of {', '.join(map(str, self.choices))}, got {value!r}")


OPTIONS: tuple[RunOption, ...] = (
    RunOption("edge", None, "target tet edge length in mm (default: paper scale)", kind=float),
    RunOption("quick", False, f"coarse mesh (edge {QUICK_EDGE:g} mm): a quick preview", kind=bool),
    RunOption("max_iter", None, f"maximum iterations in all (default {PAPER.max_iterations}; with --resume: the "
              "run's own)", kind=int),
    RunOption("loads", None, "activities as load cases, e.g. stance,walking,stairs (default: the paper's stance); "
              "'help' lists them", metavar="LIST"),
    RunOption("cycles", None, "cycles per day for --stimulus daily, e.g. walking=6000,stairs=50", metavar="LIST"),
    RunOption("body_weight", None, "body weight in N for the activities given in %%BW (default: the paper's "
              "patient)", kind=float, metavar="N"),
    RunOption("contact", "point", "hip contact on the paper's 7 nodes (default) or spread over the head",
              choices=("point", "distributed"), study=True),
    RunOption("supports", "fixed", "fixed distal condyles (default) or a knee load with a 3-2-1 support",
              choices=("fixed", "free"), study=True),
    RunOption("stimulus", "max", "combine the cases' strains: largest |strain| (default) or daily-stimulus mean "
              "(needs each case's cycles per day)", choices=("max", "daily"), study=True),
    RunOption("trabeculae", "bars", "trabecular elements: bars (the paper, default) or beams (axial + bending "
              "stimulus)", choices=("bars", "beams"), study=True),
    RunOption("surface", None, "your own closed femur surface (STL, OBJ, PLY, VTK) instead of the LLP26 mean femur",
              metavar="FILE", recorded=False),
    RunOption("side", None, "side of the --surface femur (default left)", choices=("left", "right"), recorded=False),
    RunOption("units", None, "units of the --surface file (default mm)", choices=("mm", "cm", "m", "in"),
              recorded=False),
    RunOption("preset", None, "adaptation settings of Phillips, Villette & Modenese 2015 instead of the paper's",
              choices=("phillips2015",), recorded=False),
)

#: The options by name.
BY_NAME = {o.name: o for o in OPTIONS}
#: The options ``run.json`` records, with their defaults (``--resume`` continues a run with them).
RECORDED = {o.name: o.default for o in OPTIONS if o.recorded}
#: The options a study may vary as categorical factors, by name.
STUDY_CHOICES = {o.name: o for o in OPTIONS if o.study}


def add_run_arguments(parser) -> None:
    """Add a flag for every option of :data:`OPTIONS` to an ``argparse`` parser (default None:
    an option not given is the run's default, or a resumed run's own)."""
    for o in OPTIONS:
        if o.kind is bool:
            parser.add_argument(o.flag, action="store_true", help=o.help)
            continue
        kw = {"default": None, "help": o.help}
        if o.kind is not str:
            kw["type"] = o.kind
        if o.choices is not None:
            kw["choices"] = o.choices
        if o.metavar is not None:
            kw["metavar"] = o.metavar
        parser.add_argument(o.flag, **kw)


def from_arguments(args) -> dict:
    """The options of parsed ``femurbook run`` arguments, by name (``cycles`` still as its text)."""
    return {o.name: getattr(args, o.name) for o in OPTIONS}


def parse_cycles(text) -> dict:
    """{'walking': 6000.0, ...} from 'walking=6000,stairs=50' (the ``--cycles`` text)."""
    out = {}
    for item in (text or "").split(","):
        if not item.strip():
            continue
        name, sep, value = item.partition("=")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            raise FemurbookError(f"--cycles wants name=number pairs, got {item!r}") from None
        if not sep:
            raise FemurbookError(f"--cycles wants name=number pairs, got {item!r}")
    return out


def check_choices(**given) -> None:
    """A one-line error for the first option whose value is not among its choices."""
    for name, value in given.items():
        BY_NAME[name].check(value)
