"""Mutants that survived a ``mutmut run`` against the tests written for them since.

    python benchmarks/mutation_recheck.py SURVIVORS.txt VERDICTS.txt

SURVIVORS.txt holds one mutant name a line (``mutmut results`` after the run). Each mutant is
switched on through mutmut's own trampolines in ``mutants/`` (as ``mutmut run`` does) and the
test functions written for its function (the table ``G`` below, chosen by the ``RULES``) are
called in this process; the mutant is killed if any of them fails or it runs over 60 s.
VERDICTS.txt gets ``killed NAME GROUP`` or ``SURVIVED NAME GROUP`` a line. It exists because
mutmut re-tests every mutant of a function whose covering test file changed, which on this
machine (2 cores shared) takes hours; the switch is mutmut's own, and a failing test is a kill as there.
Results: benchmarks/results/mutation.txt.
"""
import os, re, shutil, signal, sys, tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]
SURVIVORS, VERDICTS = (Path(a).resolve() for a in sys.argv[1:3])
V = Path(tempfile.mkdtemp(prefix="mutation-recheck-"))
(V / "femurbook").symlink_to(HERE / "mutants" / "femurbook")
shutil.copytree(HERE / "tests", V / "tests", ignore=shutil.ignore_patterns("__pycache__"))
os.chdir(V)
sys.path[:0] = [str(V), str(V / "tests")]
os.environ.setdefault("MPLBACKEND", "Agg")
import mutmut.mutation.trampoline as tr
import femurbook
assert femurbook.__file__.startswith(str(V)), femurbook.__file__
import test_known_answers as KA
import test_mutants_method as MM
import test_mutants_results as MR
import test_metrics as TM
import test_null_models as TN
import test_mutants_anatomy as MA
import test_mutants_loads as ML
import test_mutants_fe as MF
import test_mutants_states as MSt
import inspect


def tmp():
    return Path(tempfile.mkdtemp(dir=V))


def par(f, cases):
    return [lambda c=c: f(*c) for c in cases]


def calls(module):
    """Every test function of a module, a parametrized one once per case."""
    out = []
    for n in sorted(dir(module)):
        f = getattr(module, n)
        if not n.startswith("test_") or not callable(f):
            continue
        marks = [m for m in getattr(f, "pytestmark", []) if m.name == "parametrize"]
        if marks:
            out += par(f, [v if isinstance(v, tuple) else (v,) for v in marks[0].args[1]])
        else:
            out.append(f)
    return out


G = {
    "loads": calls(ML),
    "states": [lambda f=f: f(tmp()) if "tmp_path" in inspect.signature(f).parameters else f()
               for f in (getattr(MSt, n) for n in sorted(dir(MSt)) if n.startswith("test_"))]
              + [lambda: MM.test_read_checkpoint_refuses_another_fingerprint(tmp())],
    "fe": calls(MF) + calls(TM) + calls(MR),
    "history_row": [KA.test_history_row_by_hand, KA.test_first_history_row_has_no_change_columns,
                    KA.test_history_row_follows_its_own_parameters, KA.test_history_row_without_bars_or_without_shells,
                    KA.test_history_row_of_beams_reads_the_beam_stimulus],
    "trabecular_kind": [MM.test_trabecular_kind_and_lengths],
    "files": [KA.test_history_row_by_hand, MM.test_message_quotes_the_last_state,
              lambda: MM.test_result_load_names_a_foreign_file(tmp()),
              lambda: MM.test_result_files_that_are_not_results(tmp()),
              lambda: MM.test_tripod_run_record_by_hand(tmp()),
              lambda: MM.test_a_converged_result_reads_back_converged(tmp()),
              lambda: MM.test_a_result_without_geometry_saves_and_loads(tmp())],
    "shell_update": [MM.test_shell_update_by_hand],
    "parameters": par(MM.test_bad_parameters_are_named, MM.BAD_PARAMETERS) + [MM.test_parameters_are_stored_as_numbers,
                                                                               MM.test_parameters_round_trip_through_a_dict,
                                                                               MM.test_regeneration_floor_at_its_edges],
    "zones": par(MM.test_bad_zones_are_named, MM.BAD_ZONES) + [MM.test_zones_are_stored_as_floats],
    "convergence": [MM.test_convergence_edge_cases_by_hand, KA.test_history_row_follows_its_own_parameters],
    "limits": par(MM.test_bad_size_limits_are_named, MM.BAD_LIMITS) + [MM.test_parameters_are_stored_as_numbers,
                                                                        MM.test_section_index_and_size_by_hand,
                                                                        MM.test_margin_in_section_steps]
              + par(MM.test_bad_zones_are_named, MM.BAD_ZONES) + par(MM.test_bad_parameters_are_named, MM.BAD_PARAMETERS),
    "bar_rule": [MM.test_bar_rule_caps_and_names, MM.test_shell_update_by_hand],
    "network": [MM.test_network_inputs_by_hand] + par(MM.test_radius_bars_needs_a_positive_finite_radius,
                                                      [(0.0,), (-1.0,), (float("inf"),), (float("nan"),)]),
    "checkpoint": [lambda: MM.test_read_checkpoint_refuses_another_fingerprint(tmp())],
    "measures": calls(MR) + calls(TM),
    "anatomy": calls(MA) + calls(MR) + calls(TN) + [KA.test_femur_summary_by_hand,
                                        KA.test_femur_summary_moves_with_the_femur_and_fills_in_default_landmarks,
                                        KA.test_femur_summary_in_another_frame_and_with_default_landmarks],
    "summary": [KA.test_femur_summary_by_hand, KA.test_femur_summary_moves_with_the_femur_and_fills_in_default_landmarks,
                KA.test_femur_summary_in_another_frame_and_with_default_landmarks,
                KA.test_femur_summary_neck_centre_narrows_the_neck,
                MR.test_paper_table_shows_a_missing_value_as_a_dash_and_text_as_it_is,
                MR.test_stable_numbers_keeps_nine_significant_digits_everywhere, MR.test_paper_table_by_hand],
}
RULES = [
    (r"x__record$|x__percentiles$|x__stimulus$|x_trabecular_volume$|x_cortical_volume$", "history_row"),
    (r"x_trabeculae$|x__set_radius$|x_trabecular_lengths$|x_shell_areas$", "trabecular_kind"),
    (r"x__result_arrays$|x__result_from_arrays$|x__read_npz$|Resultǁ|x_history_csv$|x__make_result$|x__atomic_savez$", "files"),
    (r"update_shell_thickness$", "shell_update"),
    (r"AdaptationParametersǁ|x__fraction$|regeneration", "parameters"),
    (r"Mechanostatǁ__post_init__$", "zones"),
    (r"x_convergence$|x_effective_bars$|x_effective_sections$", "convergence"),
    (r"SizeLimitsǁ|x__positive$", "limits"),
    (r"update_bar_radius$|_strain_like$", "bar_rule"),
    (r"^network\.", "network"),
    (r"x_read_checkpoint$", "checkpoint"),
    (r"^summary\.", "summary"),
    (r"^measures\.", "measures"),
    (r"^anatomy\.", "anatomy"),
    (r"^loads\.|^loadcases\.", "loads"),
    (r"^bars\.|^geometry\.|^checks\.|^result\.", "fe"),
    (r"^states\.|^checkpoint\.", "states"),
]


class Timeout(Exception):
    pass


def alarm(*_):
    raise Timeout()


signal.signal(signal.SIGALRM, alarm)
names = [l.split("\t")[0].strip() for l in open(SURVIVORS) if l.strip()]
out = open(VERDICTS, "a")
for name in names:
    fn = name.rsplit("__mutmut_", 1)[0].split(".")[-1]
    mod = name.split(".")[-2]
    key = next((g for pat, g in RULES if re.search(pat, fn) or re.search(pat, mod + "." + fn)), None)
    if key is None:
        out.write(f"NOTEST {name}\n"); out.flush(); continue
    tr.set_mutant_under_test(name)
    verdict = "SURVIVED"
    signal.alarm(60)
    try:
        for f in G[key]:
            f()
    except Timeout:
        verdict = "killed"  # timeout
    except BaseException as exc:  # noqa: BLE001 - a failing test, whatever the error
        verdict = "killed"
    finally:
        signal.alarm(0)
    tr.set_mutant_under_test("")
    out.write(f"{verdict} {name} {key}\n"); out.flush()
