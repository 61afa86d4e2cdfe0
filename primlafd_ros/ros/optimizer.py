"""``optimizer``: Bayesian optimisation of the primitive parameters over the node graph.

``~/start_training`` (std_srvs/Trigger) checks its parameters and starts a training in the
background (answering at once; JSON {out, resumed}); an existing run in ``output_dir`` with the
same configuration is resumed at its next iteration. Each trial resets ``mujoco_bridge``, sets
``primitive_policy``'s parameters, records with ``bag_recorder`` and runs ``~/execute``
(``ros/graph_trials.py``); the loop is ``core.training_loop.Training``, the one ``primlafd train`` runs
in-process. ``~/cancel`` stops after the current iteration. ``~/progress``
(diagnostic_msgs/DiagnosticStatus, latched) carries key-values: state, iteration, iterations,
best_objective, first_success_iteration, successes, trials, eta_s, eval_success_rate, out
(values JSON-encoded). Outputs in ``output_dir``: history.json, best_params.yaml,
evaluation.json, bags/iter_XXX_trial_Y.mcap, bags/eval_XX.mcap.

Parameters: task ('' = the graph's), objective (lfd | time), iterations, trials_per_iteration,
seed, evaluation_trials, initial_points, search_space (YAML file, '' = Table 1), output_dir,
objective_model (LfD model JSON) or demos_dir (demonstration bags; default output_dir/demos),
recovery_timeout (s to wait for a node that stopped answering). The episode time limit is the
policy's ``time_limit``.

``cell`` (``sim`` | ``real``, issue 21): ``real`` trains with only what a real cell has (no
reset between trials, the pose error on the policy's estimate, the policy's own seated call,
a retraction back to the start pose after each trial: ``ros/graph_trials.py``). With
``operator_timeout`` > 0 each real-cell trial waits that long for an operator's verdict on
``~/judge`` (std_srvs/SetBool: data = seated); none in time, the policy's call stands. The
progress event ``awaiting_judgement`` says which trial waits.
"""
from __future__ import annotations

import dataclasses
import json
import threading
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from std_srvs.srv import SetBool, Trigger

from primlafd_ros.core.params import ParameterError
from primlafd_ros.core.learning.search_space import SearchSpace
from primlafd_ros.core.learning.skill_file import POLICY_PARAMETERS
from primlafd_ros.core.tasks.library import TaskError, TaskLibrary
from primlafd_ros.core.skills.error_bound import ErrorBound
from primlafd_ros.core.learning.training_config import OVERRIDABLE, TrainingConfig, TrainingError
from primlafd_ros.core.learning.training_loop import Training, ensure_writable
from primlafd_ros.learning.training import make_objective
from primlafd_ros.ros import node_main
from primlafd_ros.ros.client import NodeNotAnswering, RosClient
from primlafd_ros.ros.graph_trials import CELLS, REAL_CELL_SERVICES, SERVICES, GraphTrials

LEVELS = {"failed": DiagnosticStatus.ERROR, "cancelled": DiagnosticStatus.WARN}


def _no_recording(task, n, directory):
    raise TrainingError(f"the LfD objective and the initial design from demonstrations need demonstrations: "
                        f"none in {directory}; set demos_dir or "
                        f"objective_model (record them with: primlafd demos record --task {task} --out DIR)")


class OptimizerNode(Node):
    def __init__(self, **kwargs):
        super().__init__("optimizer", **kwargs)
        for name, default in (("task", ""), ("tasks_file", ""), ("objective", "lfd"), ("iterations", 40),
                              ("trials_per_iteration", 2), ("seed", 0), ("evaluation_trials", 20),
                              ("initial_points", 10), ("search_space", ""), ("output_dir", "primlafd_runs/latest"),
                              ("objective_model", ""), ("demos_dir", ""), ("recovery_timeout", 60.0),
                              # the learning configuration: a preset (core.training_config.PRESETS), each part
                              # overridable ("" keeps the preset's; progress: "true" / "false")
                              ("preset", "default"), ("optimizer", ""), ("parameterisation", ""),
                              ("progress", ""), ("initial_design", ""), ("retest_iterations", -1),
                              ("primitives", ""), ("pairing", ""), ("paired_objective", ""), ("cell", "sim"),
                              ("operator_timeout", 0.0)):
            self.declare_parameter(name, default)
        self.pub = self.create_publisher(DiagnosticStatus, "~/progress",
                                         QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.create_service(Trigger, "~/start_training", self.on_start)
        self.create_service(Trigger, "~/cancel", self.on_cancel)
        self.create_service(SetBool, "~/judge", self.on_judge)
        self._thread: threading.Thread | None = None
        self._cancel = threading.Event()
        self._awaiting: dict | None = None
        self._verdict = threading.Event()
        self._verdict_value: bool | None = None

    def p(self, name):
        return self.get_parameter(name).value

    # ------------------------------------------------------------------ services
    def _request(self):
        """The training asked for, checked before anything starts (errors name what is wrong)."""
        library = TaskLibrary.load(self.p("tasks_file") or None)
        task = self.p("task")
        if task:
            library[task]
        progress = self.p("progress")
        if progress not in ("true", "false", ""):
            raise ValueError(f"progress must be 'true', 'false' or '' (the preset's), got {progress!r}")
        # a parameter at '' (or retest_iterations at -1) keeps the preset's part
        overrides = {k: self.p(k) or None for k in OVERRIDABLE if k not in ("progress", "retest_iterations")}
        overrides["progress"] = None if progress == "" else progress == "true"
        overrides["retest_iterations"] = self.p("retest_iterations") if self.p("retest_iterations") >= 0 else None
        cfg = TrainingConfig.from_preset(self.p("preset"), overrides, task=task or "?", objective=self.p("objective"),
                                         iterations=self.p("iterations"),
                                         trials_per_iteration=self.p("trials_per_iteration"), seed=self.p("seed"),
                                         evaluation_trials=self.p("evaluation_trials"),
                                         initial_points=self.p("initial_points"))
        if self.p("cell") not in CELLS:
            raise ValueError(f"cell must be one of {', '.join(CELLS)}, got {self.p('cell')!r}")
        timeout = self.p("operator_timeout")
        if not isinstance(timeout, (int, float)) or timeout != timeout or timeout < 0:
            raise ValueError(f"operator_timeout must be a number of seconds >= 0, got {timeout!r}")
        space = SearchSpace.load(self.p("search_space") or None)
        out = ensure_writable(Path(self.p("output_dir")).expanduser().resolve())
        return cfg, space, out

    def on_start(self, request, response):
        if self._thread is not None and self._thread.is_alive():
            response.success, response.message = False, "a training is already running (call ~/cancel first)"
            return response
        try:
            cfg, space, out = self._request()
        except (TaskError, ParameterError, TrainingError, ValueError, TypeError) as exc:
            response.success, response.message = False, f"training not started: {exc}"
            self.get_logger().error(response.message)
            return response
        self._cancel.clear()
        resumed = (out / "history.json").exists()
        self.publish_progress({"state": "starting", "out": str(out), "resumed": resumed})
        self._thread = threading.Thread(target=self._train, args=(cfg, space, out), daemon=True)
        self._thread.start()
        response.success, response.message = True, json.dumps({"out": str(out), "resumed": resumed})
        return response

    def on_judge(self, request, response):
        """An operator's verdict on the real-cell trial that awaits one (data = seated)."""
        if self._awaiting is None:
            response.success, response.message = False, "no trial is awaiting a judgement"
            return response
        self._verdict_value = bool(request.data)
        self._verdict.set()
        response.success = True
        response.message = f"trial seed {self._awaiting['trial_seed']}: {'seated' if request.data else 'not seated'}"
        return response

    def _judge(self, job, policy_call: bool):
        """The operator's verdict within ``operator_timeout`` s, or None (the policy's call stands)."""
        timeout = float(self.p("operator_timeout"))
        if timeout <= 0:
            return None
        self._verdict.clear()
        self._awaiting = {"trial_seed": job.seed, "bag": job.bag, "policy_success": policy_call}
        self.publish_progress({"state": "awaiting_judgement", **self._awaiting})
        try:
            return self._verdict_value if self._verdict.wait(timeout) else None
        finally:
            self._awaiting = None

    def on_cancel(self, request, response):
        running = self._thread is not None and self._thread.is_alive()
        self._cancel.set()
        response.success = running
        response.message = "cancelling after the current iteration" if running else "no training is running"
        return response

    # ------------------------------------------------------------------ the training thread
    def _train(self, cfg: TrainingConfig, space: SearchSpace, out: Path) -> None:
        try:
            with RosClient(f"optimizer_trials_{id(self)}") as client:
                graph, policy, control = self._graph_settings(client)
                task = cfg.task if cfg.task != "?" else graph
                if {graph, policy["task"], control} != {task}:
                    raise TrainingError(f"the graph runs task {graph!r} (policy {policy['task']!r}, controller "
                                        f"{control!r}), not {task!r}: start it for {task}")
                if bool(policy["paper_exits"]) != cfg.paper_exits:
                    raise TrainingError(f"the policy's paper_exits is {bool(policy['paper_exits'])}, but primitives "
                                        f"{cfg.primitives!r} need {cfg.paper_exits}: start primitive_policy with "
                                        f"paper_exits:={str(cfg.paper_exits).lower()}")
                told = ErrorBound(float(policy["pose_error_translation"]), float(policy["pose_error_rotation"]))
                cfg = dataclasses.replace(cfg, task=task, episode_time_limit=float(policy["time_limit"]),
                                          pose_error_mm=told.mm, pose_error_deg=told.deg)
                objective, provenance, initial = make_objective(cfg, out, self.p("objective_model") or None,
                                                                self.p("demos_dir") or None, record=_no_recording)
                provenance.update(mode="ros", cell=self.p("cell"))
                library = TaskLibrary.load(self.p("tasks_file") or None)
                trials = GraphTrials(client, out, cfg.episode_time_limit, float(self.p("recovery_timeout")),
                                     log=self.get_logger().warning, cell=self.p("cell"),
                                     nominal=library[task].nominal_hole_pose.matrix(), judge=self._judge,
                                     pose_error=cfg.pose_error)
                Training(cfg, objective, trials, out, space, progress=self.publish_progress,
                         should_stop=self._cancel.is_set, provenance=provenance, initial_params=initial,
                         hole=library[task].hole).run()
        except Exception as exc:        # noqa: BLE001 -- any failure ends the training, never the node
            message = f"{type(exc).__name__}: {exc}"
            self.get_logger().error(f"training stopped: {message}")
            self.publish_progress({"state": "failed", "error": message, "out": str(out)})

    def _graph_settings(self, client):
        """(bridge task, policy {task, time_limit, paper_exits, pose_error_*}, controller task). A node that does not answer
        (restarting, say) is waited for up to ``recovery_timeout`` once, as a trial's would be."""
        real = self.p("cell") == "real"
        for attempt in range(2):
            try:
                policy = client.get_parameters("primitive_policy", ["task", *POLICY_PARAMETERS])
                # a real cell has no bridge: its robot driver runs no task
                bridge = policy["task"] if real and not client.has_service("/mujoco_bridge/reset") else \
                    client.get_parameters("mujoco_bridge", ["task"])["task"]
                return bridge, policy, client.get_parameters("impedance_controller", ["task"])["task"]
            except NodeNotAnswering as exc:
                if attempt:
                    raise
                timeout = float(self.p("recovery_timeout"))
                self.get_logger().warning(f"{exc}; waiting up to {timeout:g} s for the graph")
                client.wait_for_services(REAL_CELL_SERVICES if real else SERVICES, timeout)

    def publish_progress(self, event: dict) -> None:
        state = event.get("state", "")
        msg = DiagnosticStatus(level=LEVELS.get(state, DiagnosticStatus.OK), name="optimizer: training",
                               message=event.get("error") or f"{state}: iteration {event.get('iteration')}"
                                                            f"/{event.get('iterations')}",
                               hardware_id=self.get_name())
        msg.values = [KeyValue(key=k, value=json.dumps(v)) for k, v in event.items()]
        self.pub.publish(msg)


def progress_from_msg(msg: DiagnosticStatus) -> dict:
    return {kv.key: json.loads(kv.value) for kv in msg.values}


def main(args=None) -> None:
    node_main.run(OptimizerNode, "optimizer", args)


if __name__ == "__main__":
    main()
