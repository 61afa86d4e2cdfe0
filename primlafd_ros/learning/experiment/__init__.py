"""The paper's experiment (§4), end to end: Time vs LfD vs NoSim vs Full on the task library.

``run_experiment(config, out)``:

1. records each task's demonstrations once (in-process, the simulated person), into
   ``OUT/demos/<task>``;
2. learns every task with ``Time`` and ``LfD`` (``iterations`` x ``trials_per_iteration``, then
   ``evaluation_trials`` fresh poses), for each preset and run seed;
3. leave-one-out transfer: each task again with ``NoSim`` (box of all other tasks' skills) and
   ``Full`` (box of the ``L`` most similar ones), the library being the LfD skills of the *other*
   tasks learned with the same preset and run seed;
4. writes ``table.md``, ``table.csv``, ``figure.png``, ``curves.png``, ``similarity.png``, the
   search traces of the learned skills and ``REPORT.md``, every number read back from the runs'
   own ``history.json``.

Every job is one ``train_in_process`` run (the objects the ROS nodes wrap) in its own directory
``OUT/runs/<preset>/seed<s>/<method>/<task>``; jobs run on an engine (:mod:`primlafd_ros.learning.engine`:
local processes, one per core, or Ray tasks on a cluster) as soon as what they need is there. A
job is finished when its ``result.json`` exists, so a rerun after an interruption redoes nothing
finished (and an interrupted run, or a Ray task retried after its worker died, resumes from its
history). With several run seeds, REPORT.md judges each claim over tasks x seeds (paired sign
test, bootstrap intervals: :mod:`primlafd_ros.core.learning.significance`).
"""
from primlafd_ros.learning.experiment.config import (
                                                     LABELS,
                                                     LEARNING,
                                                     METHODS,
                                                     TRANSFER,
                                                     ExperimentConfig,
                                                     ExperimentError,
)
from primlafd_ros.learning.experiment.plan import Job, plan
from primlafd_ros.learning.experiment.report import FAILS, HOLDS, NOT_SHOWN, claims, paired, write_outputs
from primlafd_ros.learning.experiment.results import Cell, RunRow, cells, read_rows
from primlafd_ros.learning.experiment.runner import run_experiment, run_job
from primlafd_ros.learning.experiment.tables import write_table

__all__ = ["LABELS", "LEARNING", "METHODS", "TRANSFER", "ExperimentConfig", "ExperimentError", "FAILS", "HOLDS",
           "NOT_SHOWN", "claims", "paired", "write_outputs", "Cell", "RunRow", "cells", "read_rows", "Job", "plan",
           "run_experiment", "run_job", "write_table"]
