"""Parameter studies: a base case run over a grid or a list of case-key values on a
dask.distributed cluster, with a summary table and comparison plots.

``granulab study STUDY.toml`` and :func:`run_study` do the same thing.  The study file's
format is in :mod:`granulab.study.schema` (and docs/studies.md); the execution rules
(LocalCluster sizing, retries, resume) in :mod:`granulab.study.engine`.
"""
from .engine import StudyResult, default_workers, run_study
from .loader import load_study, study_from_dict
from .plan import PlannedRun, plan_runs
from .schema import StudySpec

__all__ = ["StudyResult", "StudySpec", "PlannedRun", "default_workers", "load_study", "plan_runs",
           "run_study", "study_from_dict"]
