"""Design studies: many replays over axes of controller parameters, logs and plant variations.

Orchestration above the libraries (it uses ``logging_io``, ``controller`` and ``replay``; none of
them imports it). A study is a grid of cases; each case is one (Monte Carlo) replay plus the loop
margins of its plant and controller, written as one row of a tidy Parquet table. See docs/sweep.md.

Typical use::

    study = load_study("study.toml")
    result = run_study(study, "out/", workers=2)      # serial without workers/scheduler
    result.table                                       # pandas.DataFrame, one row per case
"""

from esu.workflows.sweep.errors import StudyError, StudyFileError
from esu.workflows.sweep.evaluate import evaluate_case
from esu.workflows.sweep.robustness import robustness_figure, robustness_map
from esu.workflows.sweep.run import SweepResult, run_study
from esu.workflows.sweep.study import AXIS_KINDS, Axis, Case, Study, load_study, parse_study

__all__ = [
    "AXIS_KINDS",
    "Axis",
    "Case",
    "Study",
    "StudyError",
    "StudyFileError",
    "SweepResult",
    "evaluate_case",
    "load_study",
    "robustness_figure",
    "robustness_map",
    "parse_study",
    "run_study",
]
