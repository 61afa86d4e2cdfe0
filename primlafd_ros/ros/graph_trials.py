"""``run_trials`` for ``core.bo.Training`` over the node graph: each trial resets
``mujoco_bridge`` on its seed, sets the parameters (Table 1 and the extension) on ``primitive_policy`` (SetParameters),
records with ``bag_recorder``, runs ``~/execute``, reads the ground truth, and is scored from its
bag like an in-process trial.

A node that stops answering (a service call times out, or its server leaves the graph while we
wait) fails the attempt: the reason is kept with the trial, the graph is waited for up to
``recovery_timeout`` s and the trial is run again, once. If it fails again or the node does not
come back, :class:`TrainingError` stops the training; what was recorded so far stays.
"""
from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Sequence

from std_srvs.srv import Trigger

from ..core.bo import TrainingError, TrialJob, TrialOutcome
from ..training import trial_outcome
from .client import NodeNotAnswering, RosClient
from .episode_client import run_episode_graph

SERVICES = ("/mujoco_bridge/reset", "/primitive_policy/execute", "/bag_recorder/start")


class GraphTrials:
    def __init__(self, client: RosClient, run_dir: str | Path, time_limit: float, recovery_timeout: float = 60.0,
                 log=print):
        self.client, self.run_dir = client, Path(run_dir).resolve()
        self.time_limit, self.recovery_timeout, self.log = float(time_limit), float(recovery_timeout), log
        self.recorder_dir = Path(client.get_parameters("bag_recorder", ["output_dir"])["output_dir"]).expanduser().resolve()
        if not self.run_dir.is_relative_to(self.recorder_dir):
            raise TrainingError(f"bag_recorder writes only under {self.recorder_dir}, not into {self.run_dir}: "
                                f"start it with output_dir {self.run_dir} (or a folder above it)")
        self._close_open_recording()     # one left open by an optimizer that died mid-trial

    def __call__(self, jobs: Sequence[TrialJob]) -> list[TrialOutcome]:
        return [self._trial(j) for j in jobs]

    def _trial(self, job: TrialJob) -> TrialOutcome:
        failed = []
        bag = self.run_dir / job.bag
        for _attempt in range(2):
            try:
                t = time.perf_counter()
                # a trial runs at >= ~0.2x real time even on a loaded machine
                r = run_episode_graph(self.client, job.params, job.seed, timeout=5 * self.time_limit + 30,
                                      bag_file=os.path.relpath(bag, self.recorder_dir))
                if r["termination"] in ("not_started", "no_observations") or r["duration_s"] is None:
                    raise NodeNotAnswering(f"the episode did not run: {r.get('error') or r['termination']}")
                return trial_outcome(bag, r["success"], r["duration_s"], r["termination"], time.perf_counter() - t,
                                     failed)
            except (NodeNotAnswering, RuntimeError) as exc:
                failed.append({"reason": str(exc), "at": time.strftime("%Y-%m-%dT%H:%M:%S")})
                self.log(f"trial seed {job.seed} failed: {exc}; waiting up to {self.recovery_timeout:g} s for the graph")
                self._recover()
        raise TrainingError(f"trial seed {job.seed} ({job.bag}) failed twice: "
                            f"{'; '.join(f['reason'] for f in failed)}")

    def _recover(self) -> None:
        if not self.client.wait_for_services(SERVICES, self.recovery_timeout):
            missing = [s for s in SERVICES if s not in {n for n, _ in self.client.node.get_service_names_and_types()}]
            raise TrainingError(f"the graph did not come back within {self.recovery_timeout:g} s "
                                f"(missing {', '.join(missing)}): training stopped, history.json keeps what was done")
        self._close_open_recording()     # one left open by the failed attempt

    def _close_open_recording(self) -> None:
        try:                             # answers "not recording" when there is none
            self.client.call(Trigger, "/bag_recorder/stop", timeout=5)
        except NodeNotAnswering:
            pass
