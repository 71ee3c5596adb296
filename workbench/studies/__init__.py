"""Study files, validation and the runner.

A study (TOML, ``schema_version`` 1) names robots (bundled or by path, with overrides) and the
analyses to run with their settings; :func:`run_study` runs it and writes ``results.json``,
``arrays.npz`` and the report atomically. The GUI, the CLI (``workbench run / validate /
new-study``) and the tests all go through these functions.
"""

from workbench.studies.migrations import STUDY_SCHEMA_VERSION
from workbench.studies.registry import ANALYSES, AnalysisKind
from workbench.studies.runner import StudyResult, load_arrays, run_study
from workbench.studies.study import (AnalysisEntry, ReportSettings, RobotEntry, Study,
                                     default_study, dumps_study, load_study, parse_study,
                                     save_study, template_text, validate_file)

__all__ = ["ANALYSES", "AnalysisEntry", "AnalysisKind", "ReportSettings", "RobotEntry",
           "STUDY_SCHEMA_VERSION", "Study", "StudyResult", "default_study", "dumps_study",
           "load_arrays", "load_study", "parse_study", "run_study", "save_study",
           "template_text", "validate_file"]
