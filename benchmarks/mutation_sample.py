"""A seeded random sample of mutmut's mutants, module by module, and the killed share it estimates.

    python benchmarks/mutation_sample.py pick NAMES.txt MODULE K > SAMPLE.txt
    python benchmarks/mutation_sample.py share KILLED N_NON_EQUIVALENT

``pick``: NAMES.txt holds mutmut's listing (``mutmut results --all true``: ``name: status`` a line,
or one name a line). The mutants of MODULE (a dotted name such as ``femurbook.fe.plates``) are
sorted by name and K of them drawn with ``random.Random(MODULE)``: the same sample on every
machine and in every run, without choosing mutants by hand. Run them with
``mutmut run --max-children 1 $(cat SAMPLE.txt)``.

``share``: the killed share of a sample with its 95 % Wilson score interval, the estimate of the
whole module's share (E. B. Wilson, J. Am. Stat. Assoc. 22, 209-212, 1927).
"""
import math
import random
import sys


def names_of(path: str, module: str) -> list[str]:
    """The mutant names of ``module`` in mutmut's listing at ``path``, sorted."""
    prefix = module + "."
    out = set()
    with open(path, encoding="utf-8") as f:
        for line in f:
            name = line.strip().split(":")[0].strip()
            if name.startswith(prefix) and "__mutmut_" in name:
                rest = name[len(prefix):]
                if "." not in rest:  # femurbook.fe.plates.x_f__mutmut_3, not a submodule's
                    out.add(name)
    return sorted(out)


def pick(names: list[str], module: str, k: int) -> list[str]:
    """``k`` of ``names`` drawn with the module's own seed (all of them if ``k`` >= their number)."""
    if k >= len(names):
        return list(names)
    return sorted(random.Random(module).sample(names, k))


def wilson(killed: int, n: int, z: float = 1.959964) -> tuple[float, float, float]:
    """(share, low, high) of ``killed`` out of ``n``: the Wilson score interval at ``z``."""
    if n <= 0:
        raise ValueError("no mutants in the sample: draw at least one")
    p = killed / n
    d = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / d
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return p, centre - half, centre + half


def main(argv: list[str]) -> int:
    if len(argv) == 4 and argv[0] == "pick":
        names = names_of(argv[1], argv[2])
        if not names:
            print(f"no mutants of {argv[2]} in {argv[1]}: list them with `mutmut results --all true`",
                  file=sys.stderr)
            return 2
        print("\n".join(pick(names, argv[2], int(argv[3]))))
        return 0
    if len(argv) == 3 and argv[0] == "share":
        p, lo, hi = wilson(int(argv[1]), int(argv[2]))
        print(f"{100 * p:.1f} % killed (95 % interval {100 * lo:.1f}-{100 * hi:.1f} %)")
        return 0
    print(__doc__.strip().splitlines()[0], file=sys.stderr)
    print("usage: mutation_sample.py pick NAMES.txt MODULE K | share KILLED N", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
