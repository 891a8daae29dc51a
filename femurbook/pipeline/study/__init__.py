"""Studies: many femurs and many parameters, each run a task on ``dask.distributed``.

A study is data: a TOML file names a base configuration, the *factors* to vary and
the *outputs* to collect (chapter 10 shows two)::

    [study]
    name = "shape"
    design = "grid"            # grid | one-at-a-time | random | sobol

    [base]
    quick = true               # or edge = 4.2 (mm); max_iter = 40; figures = false

    [factors]
    mode_1 = [-2.0, 2.0]                              # shape mode 1 at -2 and +2 SD
    target_strain = {range = [1100e-6, 1400e-6], levels = 3}

    [outputs]
    collect = ["effective_bars", "bvtv.10", "neck_shaft_angle"]

``femurbook study FILE --out DIR`` (or :func:`run_study`) expands the design into
runs, runs each with :func:`femurbook.pipeline.run.run_femur` in its own folder
``DIR/run-NNN`` (checkpointed, so an interrupted study resumes where it stopped and
skips finished runs), records a failing run with its error without stopping the
others, and writes one table (``table.csv``, ``table.parquet``), the plots of each
output against each factor and a sensitivity ranking (standardised regression
coefficients; Sobol indices from SALib for a ``sobol`` design).

Every key of a study file is documented in ``docs/study-files.md`` (generated from the schema).
The runs go to a ``distributed.LocalCluster`` (one worker per core, one thread
each, the solver's BLAS/MKL threads set to match) or to an existing scheduler
(``--scheduler tcp://HOST:PORT``); there ``DIR`` must be a folder every worker
can write (a shared file system), and workers need femurbook installed.

The modules: :mod:`.catalogue` (the factors and outputs a study may name), :mod:`.schema`
(the study file's JSON Schema, its one-line errors, the generated ``docs/study-files.md``),
:mod:`.spec` (the study file: reading, the rules across keys, designs), :mod:`.runner` (the Dask tasks, the run
folders, resume), :mod:`.table` (the table, sensitivities, plots, provenance).
"""
from .catalogue import (BASE_KEYS, CATEGORICAL_FACTORS, DEFAULT_OUTPUTS, DEFAULTS, INTEGER_FACTORS,
                        LANDMARK_OUTPUTS, NUMERIC_FACTORS, OUTPUTS, StudyError, axis_label, calcar_thickness,
                        known_factors, output_value)
from .runner import (StudyLock, check_scheduler_address, check_study_folder, execute_run, finished, model_for,
                     prepare_study_folder, run_study)
from .schema import MAX_LEVELS, MAX_RUNS, check_study_data, study_files_markdown, study_schema
from .spec import DESIGNS, STUDY_FORMAT, Run, Study, load_study, params_for, parse_study, run_count, sobol_problem
from .table import (collect, cpu_model, numeric_factors, provenance, read_table, run_state, sobol_indices,
                    standardised_regression, write_outputs, write_table)

__all__ = ["run_study", "load_study", "parse_study", "read_table", "collect", "StudyError", "Study", "Run",
           "OUTPUTS", "DEFAULT_OUTPUTS", "LANDMARK_OUTPUTS", "NUMERIC_FACTORS", "CATEGORICAL_FACTORS",
           "INTEGER_FACTORS", "DEFAULTS", "BASE_KEYS", "DESIGNS", "STUDY_FORMAT", "known_factors", "output_value", "axis_label",
           "calcar_thickness", "execute_run", "model_for", "params_for", "prepare_study_folder", "run_state",
           "sobol_problem", "numeric_factors", "standardised_regression", "sobol_indices", "write_table",
           "write_outputs", "provenance", "cpu_model", "StudyLock", "check_scheduler_address", "check_study_folder",
           "finished", "MAX_LEVELS", "MAX_RUNS", "check_study_data", "study_files_markdown", "study_schema",
           "run_count"]
