"""A training's configuration (paper §4.2 and the product's departures from it): the named
presets (``default``, ``paper``), each field checked with a message naming it."""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from primlafd_ros.core.learning.pairing import PAIRED_OBJECTIVES
from primlafd_ros.core.learning.parameterisation import PARAMETERISATIONS
from primlafd_ros.core.params import NAMES, TABLE_1_NAMES
from primlafd_ros.core.skills.error_bound import ErrorBound
from primlafd_ros.core.skills.primitives import PolicyConfig
from primlafd_ros.core.learning.seeds import check_run_seed, training_seed

OBJECTIVES = ("lfd", "time")
OPTIMIZERS = ("trust_region", "gp")
#: the GP kernels of the paper's optimiser (:class:`.bo.BayesianOptimizer`)
KERNELS = ("isotropic", "ard")

#: named learning configurations: ``default`` is the product's, ``paper`` the paper-faithful one,
#: ``learner`` the default's learner without the demonstration start
PRESETS = {
    "default": {"optimizer": "trust_region", "parameterisation": "feasible", "progress": True,
                "initial_design": "demonstrations", "selection": "confident", "primitives": "guided",
                # common poses, a challenger named only once verified against the start (:mod:`.pairing`)
                "pairing": "common"},
    "paper": {"optimizer": "gp", "parameterisation": "linear", "progress": False, "initial_design": "random",
              "selection": "best_objective", "primitives": "paper", "pairing": "fresh"},
}
#: the experiment's third arm (issue 35): the default's primitives, optimiser and objective from a
#: random initial design (no demonstration start), so that the objectives and the transfer decide
#: when the first success comes; no start, so fresh poses and the best GP mean as the skill
PRESETS["learner"] = {**PRESETS["default"], "initial_design": "random", "pairing": "fresh"}
#: which hole poses a training's trials meet (:mod:`.pairing`): ``fresh`` (the paper's: every trial
#: a new one) or ``common`` (the default's: the demonstration start on a pool of poses first, then every
#: candidate on poses of that pool, its objective told as its paired difference to the start's, and the
#: skill a candidate verified on every seat of the start's pool, else the start)
PAIRINGS = ("fresh", "common")
#: which primitives a configuration learns: ``guided`` (the 21 of Table 1 and the extension: the
#: search that feels for the opening, the insertion the torque aligns) or ``paper`` (eq. 4-7, Table 1)
PRIMITIVES = {"guided": NAMES, "paper": TABLE_1_NAMES}


def ends_by_paper_exits(primitives: str) -> bool:
    """Whether primitives ``primitives`` end only by the exit conditions of eq. 4-7 (the paper's;
    :attr:`.primitives.PolicyConfig.paper_exits`). A skill file's provenance is read by it too."""
    return primitives == "paper"
SELECTIONS = ("confident", "model", "best_objective")
#: seats_then_time's race, in shares of start_share: 40 x 2 trials give a pool of 16 poses and 24
#: trials to verify on it (14 untried seats a candidate: one lost midway leaves room for the next)
TIMED_RACE = 1.5
INITIAL_DESIGNS = ("demonstrations", "random")


#: the preset's parts a command line or a node parameter may override
OVERRIDABLE = ("optimizer", "parameterisation", "progress", "initial_design", "retest_iterations", "primitives",
               "pairing", "paired_objective")


class TrainingError(RuntimeError):
    """Training cannot go on (a node stopped answering and did not come back, bad output dir...)."""


@dataclass(frozen=True)
class TrainingConfig:
    task: str
    objective: str = "lfd"
    iterations: int = 40
    trials_per_iteration: int = 2
    seed: int = 0
    evaluation_trials: int = 20
    initial_points: int = 10
    episode_time_limit: float = 20.0      # s of sim time per trial
    kernel: str = "isotropic"             # the GP's kernel (BayesianOptimizer.KERNELS)
    optimizer: str = "trust_region"       # OPTIMIZERS: trust-region BO, or skopt's global GP-EI (paper)
    parameterisation: str = "feasible"    # core.parameterisation: feasible (warped) or linear (paper)
    progress: bool = True                 # LfD progress terms (core.objectives); off in the paper
    initial_design: str = "demonstrations"  # start at parameters read off the demos (core.demo_prior), or random
    selection: str = "confident"          # the skill: the start unless the GP is sure an iterate beats it,
                                          # the iterate of best GP mean ("model"), or of best J (paper)
    region: float = 0.4                   # trust region: initial side in the unit cube (core.trust_region)
    perturbed_dims: float = 5.0           # trust region: coordinates moved per candidate, on average
    retest_iterations: int = 0            # the last N iterations re-run the incumbent (best GP mean) instead of asking
    primitives: str = "guided"            # PRIMITIVES: guided (Table 1 + extension) or paper (eq. 4-7, Table 1)
    pairing: str = "common"               # PAIRINGS: common (paired against the start; needs one), or fresh poses
    start_share: float = 0.2              # common pairing: the share of iterations that run the start on the pool
    #: common pairing: what a candidate is told and verified on (:mod:`.pairing`): ``seats_then_time``
    #: (seats, then time to seat, then time above 20 N) or ``seats`` (the paired seats alone)
    paired_objective: str = "seats_then_time"
    pose_error_mm: float = 5.0            # the hole-pose error bound, +- mm per axis (paper §4.1; --pose-error)
    pose_error_deg: float = 6.0           # and +- deg per axis: the trials' error, and what the policy is told

    @classmethod
    def preset(cls, name: str, **overrides) -> "TrainingConfig":
        """A configuration from a named preset (:data:`PRESETS`), any field overridden."""
        if name not in PRESETS:
            raise ValueError(f"unknown preset {name!r}; use one of {', '.join(PRESETS)}")
        return cls(**{**PRESETS[name], **overrides})

    @classmethod
    def from_preset(cls, name: str, overrides: dict, **fields) -> "TrainingConfig":
        """A preset with the :data:`OVERRIDABLE` parts given in ``overrides`` (``None``: the
        preset's), and the run's ``fields`` (task, objective, iterations, ...)."""
        unknown = sorted(set(overrides) - set(OVERRIDABLE))
        if unknown:
            raise ValueError(f"cannot override {', '.join(unknown)} of a preset; only {', '.join(OVERRIDABLE)}")
        return cls.preset(name, **fields, **{k: v for k, v in overrides.items() if v is not None})

    def __post_init__(self):
        if self.objective not in OBJECTIVES:
            raise ValueError(f"unknown objective {self.objective!r}; use one of {', '.join(OBJECTIVES)}")
        for name in ("iterations", "trials_per_iteration"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v <= 0:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        if not isinstance(self.evaluation_trials, int) or self.evaluation_trials < 0:
            raise ValueError(f"evaluation_trials must be an integer >= 0, got {self.evaluation_trials!r}")
        if not isinstance(self.initial_points, int) or self.initial_points < 1:
            raise ValueError(f"initial_points must be a positive integer, got {self.initial_points!r}")
        if not (math.isfinite(self.episode_time_limit) and self.episode_time_limit > 0):
            raise ValueError(f"episode_time_limit must be positive, got {self.episode_time_limit!r}")
        if self.kernel not in KERNELS:
            raise ValueError(f"unknown kernel {self.kernel!r}; use one of {', '.join(KERNELS)}")
        if self.optimizer not in OPTIMIZERS:
            raise ValueError(f"unknown optimizer {self.optimizer!r}; use one of {', '.join(OPTIMIZERS)}")
        if self.parameterisation not in PARAMETERISATIONS:
            raise ValueError(f"unknown parameterisation {self.parameterisation!r}; "
                             f"use one of {', '.join(PARAMETERISATIONS)}")
        if self.initial_design not in INITIAL_DESIGNS:
            raise ValueError(f"unknown initial_design {self.initial_design!r}; use one of {', '.join(INITIAL_DESIGNS)}")
        if self.initial_design == "demonstrations" and self.optimizer != "trust_region":
            raise ValueError("initial_design 'demonstrations' needs optimizer 'trust_region' "
                             "(skopt's GP-EI draws its own random initial points)")
        if not (0 < self.region <= 1.6) or not (1 <= self.perturbed_dims <= 21):
            raise ValueError(f"region must be in (0, 1.6] and perturbed_dims in [1, 21], got "
                             f"{self.region!r}, {self.perturbed_dims!r}")
        if self.selection not in SELECTIONS:
            raise ValueError(f"unknown selection {self.selection!r}; use one of {', '.join(SELECTIONS)}")
        if self.selection in ("model", "confident") and self.optimizer != "trust_region":
            raise ValueError(f"selection {self.selection!r} needs optimizer 'trust_region'")
        r = self.retest_iterations
        if isinstance(r, bool) or not isinstance(r, int) or not 0 <= r < self.iterations:
            raise ValueError(f"retest_iterations must be an integer in [0, iterations), got {r!r}")
        if r and self.selection == "best_objective":
            raise ValueError("retest_iterations needs selection 'model' or 'confident' (the incumbent is the best GP mean)")
        if not isinstance(self.progress, bool):
            raise ValueError(f"progress must be true or false, got {self.progress!r}")
        if self.pairing not in PAIRINGS:
            raise ValueError(f"unknown pairing {self.pairing!r}; use one of {', '.join(PAIRINGS)}")
        if self.paired_objective not in PAIRED_OBJECTIVES:
            raise ValueError(f"unknown paired_objective {self.paired_objective!r}; use one of {', '.join(PAIRED_OBJECTIVES)}")
        if not (isinstance(self.start_share, (int, float)) and 0 < self.start_share < 1):
            raise ValueError(f"start_share must be in (0, 1), got {self.start_share!r}")
        if self.primitives not in PRIMITIVES:
            raise ValueError(f"unknown primitives {self.primitives!r}; use one of {', '.join(PRIMITIVES)}")
        self.pose_error                                # a bad bound: ValueError naming it
        check_run_seed(self.seed)
        training_seed(self.seed, self.iterations, self.trials_per_iteration - 1, self.trials_per_iteration)

    @property
    def paper_exits(self) -> bool:
        """Whether its primitives end only by the exit conditions of eq. 4-7 (:func:`ends_by_paper_exits`)."""
        return ends_by_paper_exits(self.primitives)

    def policy(self) -> PolicyConfig:
        """The primitives' fixed settings its trials run with (both paths, and the skill's evaluation)."""
        return PolicyConfig(time_limit=float(self.episode_time_limit), paper_exits=self.paper_exits,
                            pose_error=self.pose_error)

    @property
    def pose_error(self) -> ErrorBound:
        """The bound on the hole-pose error its trials meet (:mod:`.skills.error_bound`)."""
        return ErrorBound.from_units(self.pose_error_mm, self.pose_error_deg)

    @property
    def paired(self) -> bool:
        """Whether the trials are paired against the demonstration start (common pairing needs one)."""
        return self.pairing == "common" and self.initial_design == "demonstrations"

    @property
    def timed(self) -> bool:
        """Whether paired candidates are also judged on their time to seat (``seats_then_time``)."""
        return self.paired and self.paired_objective == "seats_then_time"

    @property
    def start_iterations(self) -> int:
        """Common pairing: how many iterations run the start on the pool (at least 1, leaving one to learn)."""
        return max(1, min(self.iterations - 1, round(self.start_share * self.iterations)))

    @property
    def max_start_iterations(self) -> int:
        """Common pairing: the most iterations the start may run while its pool shows no failure
        (twice ``start_iterations``, leaving the race and one new candidate)."""
        return max(self.start_iterations, min(2 * self.start_iterations,
                                              self.iterations - self.racing_iterations - 1))

    @property
    def racing_iterations(self) -> int:
        """Common pairing: how many last iterations re-run the incumbent on more pool poses (the
        ``start_share`` of them, ``TIMED_RACE`` times that with seats_then_time, leaving at least one
        new candidate; ``retest_iterations``, if set, instead)."""
        if not self.paired:
            return 0
        if self.retest_iterations:
            return self.retest_iterations
        # timed, every candidate that keeps the seats is promising and a race may lose one midway:
        # half as long again, so that a second one can still be verified on the whole pool
        share = self.start_share * (TIMED_RACE if self.paired_objective == "seats_then_time" else 1.0)
        return max(0, min(self.iterations - self.start_iterations - 1, round(share * self.iterations)))

    @property
    def learned_names(self) -> tuple:
        """The parameters the optimiser moves (the others stay 0: :mod:`.params`)."""
        return PRIMITIVES[self.primitives]

    def identity(self) -> dict:
        """What a resumed run must share with the run it continues (iterations may grow)."""
        d = asdict(self)
        d.pop("iterations")
        d.pop("evaluation_trials")
        return d
