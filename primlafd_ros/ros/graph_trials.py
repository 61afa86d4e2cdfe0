"""``run_trials`` for ``core.training_loop.Training`` over the node graph: each trial resets
``mujoco_bridge`` on its seed, sets the parameters (Table 1 and the extension) on ``primitive_policy`` (SetParameters),
records with ``bag_recorder``, runs ``~/execute``, reads the ground truth, and is scored from its
bag like an in-process trial.

A node that stops answering (a service call times out, or its server leaves the graph while we
wait) fails the attempt: the reason is kept with the trial, the graph is waited for up to
``recovery_timeout`` s and the trial is run again, once. If it fails again or the node does not
come back, :class:`TrainingError` stops the training; what was recorded so far stays.

``cell="real"`` (issue 21) uses only what a real cell has: the bridge is reset once, before the
first trial (``hole_error:=false``: the hole in its fixture at the nominal pose) and never again;
each trial gives the policy the estimate ``core.pose_error.estimate_from_error(nominal,
delta(seed))`` (the same seeded error as the simulation's, so runs stay comparable); success is
the policy's own seated call, or the operator's (``judge``: a callable answering True / False, or
None to let the policy's call stand); after each trial (and before the first one of a run or a resumed run)
``/primitive_policy/retract`` takes the peg out and back to the start pose, and a retraction
that fails stops the training (:class:`RetractionFailed`). The bridge's ground truth (``~/evaluate``, simulation only) is read
only to audit: each trial's ``audit`` keeps the policy's call, the judge's, the truth, the
estimate's error and the distance of the trial's first pose from the start pose.
"""
from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Sequence

from std_srvs.srv import Trigger

from primlafd_ros.core.robot.pose_error import Perturbation, estimate_from_error
from primlafd_ros.core.skills.error_bound import ErrorBound
from primlafd_ros.core.learning.training_config import TrainingError
from primlafd_ros.core.learning.training_loop import TrialJob, TrialOutcome
from primlafd_ros.learning.training import trial_outcome
from primlafd_ros.ros.client import NodeNotAnswering, RosClient
from primlafd_ros.ros.episode_client import reset_with_the_hole_in_its_fixture, run_episode_graph

SERVICES = ("/mujoco_bridge/reset", "/primitive_policy/execute", "/bag_recorder/start")
REAL_CELL_SERVICES = ("/primitive_policy/execute", "/primitive_policy/retract", "/bag_recorder/start")
CELLS = ("sim", "real")


class RetractionFailed(TrainingError):
    """The real cell's retraction could not free the peg or reach the start pose."""


class GraphTrials:
    def __init__(self, client: RosClient, run_dir: str | Path, time_limit: float, recovery_timeout: float = 60.0,
                 log=print, cell: str = "sim", nominal=None, judge=None, pose_error: ErrorBound = ErrorBound()):
        if cell not in CELLS:
            raise TrainingError(f"unknown cell {cell!r}: use one of {', '.join(CELLS)}")
        if cell == "real" and nominal is None:
            raise TrainingError("a real cell needs the task's nominal hole pose")
        self.cell, self.nominal, self.judge, self._reset_done = cell, nominal, judge, False
        self.pose_error = pose_error      # a real cell's seeded estimate errors lie inside it
        self._at_start = False            # the arm is where the last retraction left it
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
                if self.cell == "real":
                    return self._real_trial(job, bag, t, failed)
                # a trial runs at >= ~0.2x real time even on a loaded machine
                r = run_episode_graph(self.client, job.params, job.seed, timeout=5 * self.time_limit + 30,
                                      bag_file=os.path.relpath(bag, self.recorder_dir))
                self._check_ran(r)
                return trial_outcome(bag, r["success"], r["duration_s"], r["termination"], time.perf_counter() - t,
                                     failed)
            except TrainingError:
                raise                        # a failed retraction: not to be retried
            except (NodeNotAnswering, RuntimeError) as exc:
                failed.append({"reason": str(exc), "at": time.strftime("%Y-%m-%dT%H:%M:%S")})
                self.log(f"trial seed {job.seed} failed: {exc}; waiting up to {self.recovery_timeout:g} s for the graph")
                self._recover()
        raise TrainingError(f"trial seed {job.seed} ({job.bag}) failed twice: "
                            f"{'; '.join(f['reason'] for f in failed)}")

    @staticmethod
    def _check_ran(r: dict) -> None:
        if r["termination"] in ("not_started", "no_observations") or r["duration_s"] is None:
            raise NodeNotAnswering(f"the episode did not run: {r.get('error') or r['termination']}")

    def _real_trial(self, job: TrialJob, bag: Path, t: float, failed: list) -> TrialOutcome:
        if not self._reset_done:          # once: the cell as it stands, the hole in its fixture
            if self.client.has_service("/mujoco_bridge/reset"):          # simulated; a real cell has none
                reset_with_the_hole_in_its_fixture(self.client)
            self._reset_done = True
        if not self._at_start:            # a resumed run, a retried attempt: start from the start pose
            self._retract(f"before trial seed {job.seed}")
        self._at_start = False
        delta = Perturbation.of(self.pose_error).sample(job.seed)
        r = run_episode_graph(self.client, job.params, job.seed, timeout=5 * self.time_limit + 30,
                              bag_file=os.path.relpath(bag, self.recorder_dir), reset=False,
                              hole_estimate=estimate_from_error(self.nominal, delta))
        self._check_ran(r)
        policy = bool(r["policy_success"])
        verdict = self.judge(job, policy) if self.judge is not None else None
        success = policy if verdict is None else bool(verdict)
        audit = {"cell": "real", "policy_success": policy, "judge": "policy" if verdict is None else "operator",
                 "truth_success": r["success"], "estimate_error": [round(float(v), 6) for v in delta],
                 "start_error_mm": r.get("start_error_mm"), "start_error_deg": r.get("start_error_deg"),
                 "resets": r.get("resets")}
        audit["retraction"] = self._retract(f"after trial seed {job.seed} ({job.bag})")
        out = trial_outcome(bag, success, r["duration_s"], r["termination"], time.perf_counter() - t, failed)
        out.audit = audit
        return out

    def _retract(self, when: str) -> dict:
        answer = self.client.call(Trigger, "/primitive_policy/retract", timeout=5 * 20.0 + 30)
        result = json.loads(answer.message)
        if result.get("termination") == "not_started":
            raise NodeNotAnswering(f"retraction did not run: {result.get('error')}")
        if not answer.success:
            steps = ", ".join(f"{p['name']}: {p['reason']}" for p in result.get("primitives", []))
            raise RetractionFailed(f"retraction {when} failed ({result.get('termination')}: {steps}): the peg did "
                                   f"not come free or the arm did not reach the start pose; training stopped, "
                                   f"history.json keeps every finished iteration; free the peg and resume")
        self._at_start = True
        return {"termination": result["termination"], "duration_s": round(float(result["duration_s"]), 3)}

    def _recover(self) -> None:
        services = SERVICES if self.cell == "sim" else REAL_CELL_SERVICES
        if not self.client.wait_for_services(services, self.recovery_timeout):
            missing = [s for s in services if s not in {n for n, _ in self.client.node.get_service_names_and_types()}]
            raise TrainingError(f"the graph did not come back within {self.recovery_timeout:g} s "
                                f"(missing {', '.join(missing)}): training stopped, history.json keeps what was done")
        self._close_open_recording()     # one left open by the failed attempt

    def _close_open_recording(self) -> None:
        try:                             # answers "not recording" when there is none
            self.client.call(Trigger, "/bag_recorder/stop", timeout=5)
        except NodeNotAnswering:
            pass
