"""Typed settings of a training run (the schema behind ``conf/train.yaml``)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
from typing import Any

from loat_graph.a3c.registry import method_name
from loat_graph.graph import ZoneSettings
from loat_graph.numerics import NUMERICS
from loat_graph.policy.build import PolicyConfig
from loat_graph.policy.graphs import TARGET_PRIORS
from loat_graph.policy.walks import WALK_GOALS
from loat_graph.sim.detector import NoiseModel
from loat_graph.sim.visibility import DetectorConfig
from loat_graph.validation import (
    SettingError,
    at_least,
    between,
    check_fields,
    greater_than,
    non_empty,
    one_of,
)

BACKENDS = ("single", "local", "ray")


@dataclass(frozen=True)
class A3CConfig:
    """A3C hyper-parameters (defaults: HOZ's) and the run's budget.

    Args:
        lr: Adam learning rate (1e-4).  gamma: discount (0.99).  tau: GAE lambda (1.0).
        entropy_coef: 0.01.  value_coef: 0.5.  max_grad_norm: gradient clipping (100, as SAVN/HOZ).
        rollout: decisions per update (n-step) on each of a worker's episodes.
        envs_per_worker: episodes a worker steps in lockstep, batching their policy calls
            (A2C-style inside each asynchronous worker; 1 is HOZ's one episode per worker).
        workers: worker processes (or Ray actors).
        backend: ``single`` (one process, for debugging and tests), ``local`` (torch
            multiprocessing) or ``ray``.  ray_address: ``auto`` or ``host:port`` of a running
            cluster (None starts a local one).
        total_decisions: stop after this many decisions.  max_minutes: or after this wall time.
    """

    name: str = "a3c"
    lr: float = 1e-4
    gamma: float = 0.99
    tau: float = 1.0
    entropy_coef: float = 0.01
    value_coef: float = 0.5
    max_grad_norm: float = 100.0
    rollout: int = 10
    envs_per_worker: int = 4
    workers: int = 2
    backend: str = "local"
    ray_address: str | None = None
    total_decisions: int = 60_000  # conf/algo/a3c.yaml says the same (tests/test_configs.py)
    max_minutes: float | None = None
    max_worker_restarts: int = 3

    def __post_init__(self) -> None:
        if self.name != "a3c":
            raise ValueError(f"algo.name={self.name!r}: A3CConfig is algo=a3c")
        check_fields(self, "algo.", A3C_RULES)
        if self.backend not in BACKENDS:
            raise ValueError(f"algo.backend={self.backend!r}: expected one of {BACKENDS}")


@dataclass(frozen=True)
class A2CConfig:
    """Synchronous, batched A2C (the synchronous twin of A3C, same loss, averaged over the
    batch): each of ``workers`` processes steps ``envs_per_worker`` zone episodes in lockstep
    (``VecZoneEnv``), one batched policy forward per decision; gradients are averaged across
    workers (``torch.distributed``, gloo) before every optimizer step.

    Args:
        lr: Adam learning rate.  gamma: discount per low-level action (semi-MDP: a decision
            that took k actions is discounted by gamma ** k).  tau: GAE lambda.
        entropy_coef, value_coef, max_grad_norm: as A3C (means instead of sums).
        rollout: decisions T per update on each episode.  envs_per_worker: N (1-1024).
        workers: W processes (1 runs in the main process).  backend: ``single`` or ``local``.
        normalize_advantages: per update (off for A2C by default, as cleanrl's a2c).
        anneal_lr: decay the learning rate linearly from ``lr`` to 0 over ``total_decisions``
            (cleanrl's ``anneal_lr``); a resumed run continues the schedule.
        weight_decay: decoupled weight decay (AdamW, Loshchilov & Hutter 2019): each step
            shrinks the weights by ``lr * weight_decay``; 0 (the default) is plain Adam.
        aux_coef: weight of the auxiliary target-location loss (zone method with
            ``model.locate_head=true``): binary cross-entropy of the head's per-zone logit
            against whether some pose of the zone sees the target, a label from the training
            scenes' ground truth, never a policy input; 0 (the default) trains no head.
        total_decisions, max_minutes, max_worker_restarts: the budget, as A3C.
    """

    name: str = "a2c"
    lr: float = 3e-4
    gamma: float = 0.99
    tau: float = 0.95
    entropy_coef: float = 0.01
    value_coef: float = 0.5
    max_grad_norm: float = 0.5
    rollout: int = 8
    envs_per_worker: int = 128
    workers: int = 2
    backend: str = "local"
    normalize_advantages: bool = False
    anneal_lr: bool = False
    weight_decay: float = 0.0
    aux_coef: float = 0.0
    total_decisions: int = 2_000_000
    max_minutes: float | None = None
    max_worker_restarts: int = 0

    def __post_init__(self) -> None:
        expected = "ppo" if isinstance(self, PPOConfig) else "a2c"
        if self.name != expected:
            raise ValueError(f"algo.name={self.name!r}: expected {expected!r}")
        check_fields(self, "algo.", PPO_RULES if isinstance(self, PPOConfig) else A2C_RULES)
        if self.backend not in ("single", "local"):
            raise ValueError(
                f"algo.backend={self.backend!r}: algo={self.name} runs on "
                "'single' or 'local' (Ray serves algo=a3c)"
            )


@dataclass(frozen=True)
class PPOConfig(A2CConfig):
    """PPO over the same batched rollouts (recurrent, as cleanrl's ``ppo_atari_lstm``):
    ``epochs`` passes over each rollout in ``minibatches`` minibatches of whole episode streams,
    clipped surrogate with ``clip``; advantages normalised per minibatch."""

    name: str = "ppo"
    lr: float = 3e-4
    clip: float = 0.2
    epochs: int = 4
    minibatches: int = 4
    normalize_advantages: bool = True

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.minibatches > self.envs_per_worker:
            raise SettingError(
                "algo.minibatches",
                f"must be <= algo.envs_per_worker={self.envs_per_worker}, got {self.minibatches}",
            )


#: Ranges of the algorithms' settings (types come from the annotations).
_COMMON_RULES = {
    "lr": greater_than(0),
    "gamma": between(0, 1, low_open=True),
    "tau": between(0, 1),
    "entropy_coef": at_least(0),
    "value_coef": at_least(0),
    "max_grad_norm": greater_than(0),
    "rollout": at_least(1),
    "total_decisions": at_least(1),
    "max_minutes": greater_than(0),
    "max_worker_restarts": at_least(0),
}
A3C_RULES = {
    **_COMMON_RULES,
    "envs_per_worker": at_least(1),
    "workers": at_least(1),
    "ray_address": non_empty,
}
A2C_RULES = {
    **_COMMON_RULES,
    "envs_per_worker": between(1, 1024),
    "workers": between(1, 64),
    "weight_decay": at_least(0),
    "aux_coef": at_least(0),
}
PPO_RULES = {
    **A2C_RULES,
    "clip": between(0, 1, low_open=True, high_open=True),
    "epochs": at_least(1),
    "minibatches": at_least(1),
}


ALGOS = {"a3c": A3CConfig, "a2c": A2CConfig, "ppo": PPOConfig}


def algo_config(d: dict[str, Any]) -> A3CConfig | A2CConfig:
    """The algorithm's typed settings from a dict (its ``name`` picks the class)."""
    d = dict(d)
    d.pop("_target_", None)
    name = d.get("name", "a3c")
    if not isinstance(name, str) or name not in ALGOS:
        raise ValueError(f"algo.name={name!r}: expected one of {tuple(ALGOS)}")
    fields = set(ALGOS[name].__dataclass_fields__)
    unknown = sorted(set(d) - fields)
    if unknown:
        raise ValueError(
            f"algo.{unknown[0]}: not a setting of algo={name} (its settings: {sorted(fields)})"
        )
    return ALGOS[name](**d)


def settings_of(cls: type, d: dict[str, Any], prefix: str) -> dict[str, Any]:
    """``d``, refused (naming ``prefix + key``) if it is not a mapping or has a key that is
    not a setting of the dataclass ``cls``."""
    if not isinstance(d, dict):
        raise SettingError(prefix.rstrip("."), f"expected a mapping of settings, got {d!r}")
    unknown = sorted(set(d) - set(cls.__dataclass_fields__), key=str)
    if unknown:
        raise SettingError(
            f"{prefix}{unknown[0]}", f"not a setting (known: {sorted(cls.__dataclass_fields__)})"
        )
    return d


@dataclass(frozen=True)
class LowLevelConfig:
    """Settings of the low-level (one action per decision) learned baselines.

    Args:
        subgoal: feed HOZ's sub-goal zone (Dijkstra on the room-type prior graph from the
            agent's matched zone to the target's most likely zone) as a feature (HOZ's own
            design); False is SAVN's non-adaptive A3C on detections and the target embedding.
        hidden: LSTM width.
    """

    subgoal: bool = False
    hidden: int = 128

    def __post_init__(self) -> None:
        check_fields(self, "lowlevel.", {"hidden": at_least(1)})


@dataclass(frozen=True)
class RunConfig:
    """A whole training run.

    Args:
        name: run name (used for the output folder).  out_dir: where checkpoints and logs go.
        suite: target suite; training uses its seen targets on train scenes, val its val episodes.
        method: registered name of the method (``conf/method``, ``loat_graph.a3c.registry``):
            ``zone``, the zone-subgoal policy, or ``lowlevel``, a low-level policy.
        lowlevel: settings of the low-level methods (unused by the zone method).
        init_checkpoint: start from these weights (LOAT stage 2 starts from stage 1).
        train_only_fusion: freeze everything but the fusion layers (LOAT stage 2).
        target_prior: what each zone's target-prior input (``ZoneObs.prior_target``) holds:
            ``room`` (default; HOZ's), the matched room-type prior's frequency of the target, or
            ``pose_model``, the mean over the zone's poses of the shipped pose model's
            probability of seeing the target from the landmarks the map records there
            (:mod:`loat_graph.baselines.pose_belief`; zone method, needs ``use_prior``).
            Checkpoints written before the field existed are ``room``.
        walk_goal: where a walk to a zone ends (:mod:`loat_graph.policy.walks`): ``anchor``
            (default; HOZ's, the zone's one anchor pose whatever the target) or
            ``pose_model``, the zone's pose the shipped pose model rates most likely to see the
            target from the map and the room-type prior (zone method; the controller reads the
            prior whatever ``use_prior`` says of the policy's inputs); ``pose_model_ties`` (the
            same goals, shortest paths tie-broken toward the pose model's likely poses) or
            ``near`` (the end pose among the zone's likely poses chosen with the agent's
            distance to them, paths as ``pose_model_ties``) or ``near_best`` (``near``'s walk,
            then on to ``pose_model``'s goal; :mod:`loat_graph.policy.walks`).
            Training, validation and the checkpoint's ``loat-eval`` agent all walk so.
            Checkpoints written before the field existed are ``anchor``.
        map_dropout: training augmentation of the synchronous trainers (``algo=a2c|ppo``,
            zone method): each training episode's map prior hides each category with this
            probability (0 = off); validation and evaluation see the whole map.
        zone_variants: training augmentation of the synchronous trainers (zone method): each
            training episode's room is mapped by one of this many zone graphs, the run's own
            (``zones``) and ones clustered with the seeds ``zones.seed + 1`` .. (other
            partitions of the same room into the same number of zones, each with the
            room-type prior of its own clustering); 1 = off. Validation and evaluation use
            the run's own graphs.
        progress_reward: a training reward of the synchronous trainers (zone method):
            potential-based shaping (Ng et al. 1999) with the potential -c d(s), d the fewest
            actions from the agent's pose to a pose that sees the target (train scenes'
            ground truth, a reward and never an input). A decision of k actions from s to s'
            earns c (d(s) - gamma^k d(s')) more, with d = 0 once the episode has ended, so an
            episode's shaping sums, discounted, to c d(s_0) whatever the policy does: the
            optimal policy is unchanged. c = this value, per action (0 = off).
        eval_every: decisions between validation runs.  val_suites: whose committed val
            episodes select the checkpoint (default: ``suite``'s).  val_episodes: how many of
            them, spread evenly over the lists (None = all).
        checkpoint_every: decisions between checkpoints of the latest state.
        resume: continue from ``out_dir/last.pt`` if it exists.
        numerics: which CPU kernels the run's float arithmetic uses (:mod:`loat_graph.numerics`):
            ``native`` (default; torch's per-CPU choice, repeatable on one machine type) or
            ``portable`` (MKL's COMPATIBLE branch, which MKL documents to agree across
            Intel and non-Intel CPUs, and ATen's non-SIMD default kernels; about 0.6 times the
            speed). A resume with the other one is refused; checkpoints written before the
            field existed are ``native``.
        detector: the detector of the training and validation episodes (``conf/detector``:
            ``exact``, the default, ``realistic``, ``harsh``); a resume with another one is
            refused. Config files and checkpoints written before the field existed are exact.
    """

    name: str = "run"
    out_dir: str = "runs/run"
    seed: int = 0
    suite: str = "hoz22"
    method: str = "zone"
    policy: PolicyConfig = field(default_factory=PolicyConfig)
    lowlevel: LowLevelConfig = field(default_factory=lambda: LowLevelConfig())
    algo: A3CConfig | A2CConfig = field(default_factory=A3CConfig)
    graph: ZoneSettings = field(default_factory=ZoneSettings)
    look_around: bool = False
    use_prior: bool = True
    target_prior: str = "room"
    walk_goal: str = "anchor"
    map_dropout: float = 0.0
    zone_variants: int = 1
    progress_reward: float = 0.0
    init_checkpoint: str | None = None
    train_only_fusion: bool = False
    eval_every: int = 5_000
    val_suites: tuple[str, ...] | None = None
    val_episodes: int | None = 200
    checkpoint_every: int = 2_000
    log_every_episodes: int = 20
    resume: bool = False
    progress: bool = True
    numerics: str = "native"
    detector: DetectorConfig = field(default_factory=DetectorConfig)

    def __post_init__(self) -> None:
        if not isinstance(self.detector, DetectorConfig):
            raise SettingError("detector", f"expected a DetectorConfig, got {self.detector!r}")
        if isinstance(self.val_suites, list):
            object.__setattr__(self, "val_suites", tuple(self.val_suites))
        check_fields(self, "", RUN_RULES)
        object.__setattr__(self, "method", method_name(self.method))  # legacy paths: short names
        synchronous_zone = self.method == "zone" and isinstance(self.algo, A2CConfig)
        for key, on in (
            ("map_dropout", self.map_dropout > 0),
            ("zone_variants", self.zone_variants > 1),
        ):
            if on and not synchronous_zone:
                raise SettingError(
                    key,
                    f"is an augmentation of the zone method's algo=a2c|ppo, not of method="
                    f"{self.method} algo={self.algo.name}",
                )
        if self.progress_reward > 0 and not synchronous_zone:
            raise SettingError(
                "progress_reward",
                f"is a training reward of the zone method's algo=a2c|ppo, not of method="
                f"{self.method} algo={self.algo.name}",
            )
        if self.target_prior == "pose_model" and (self.method != "zone" or not self.use_prior):
            raise SettingError(
                "target_prior",
                f"pose_model is the zone method's target input and reads the room-type prior: "
                f"it needs method=zone and use_prior=true (got method={self.method}, "
                f"use_prior={self.use_prior})",
            )
        if self.walk_goal != "anchor" and self.method != "zone":
            raise SettingError(
                "walk_goal",
                f"{self.walk_goal} ends the zone method's walks to zones: it needs method=zone "
                f"(got method={self.method})",
            )
        if self.policy.rule_prior > 0 and (self.method != "zone" or not self.use_prior):
            raise SettingError(
                "model.rule_prior",
                f"{self.policy.rule_prior} > 0 puts the rule prior on the zone policy's actor, "
                f"which reads each zone's target prior: it needs method=zone and use_prior=true "
                f"(got method={self.method}, use_prior={self.use_prior})",
            )
        aux = getattr(self.algo, "aux_coef", 0.0)
        if aux > 0 and (self.method != "zone" or not self.policy.locate_head):
            raise SettingError(
                "algo.aux_coef",
                f"{aux} > 0 trains the zone policy's target-location head, so it needs "
                f"method=zone and model.locate_head=true (got method={self.method}, "
                f"model.locate_head={self.policy.locate_head})",
            )

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @staticmethod
    def from_dict(d: dict[str, Any]) -> RunConfig:
        """The settings from ``to_dict``'s form (a checkpoint's ``config``); a missing,
        unknown or bad key is a ``ValueError`` naming it."""
        d = dict(settings_of(RunConfig, d, ""))
        graph = dict(settings_of(ZoneSettings, d.pop("graph", {}), "graph."))
        if isinstance(d.get("val_suites"), list):
            d["val_suites"] = tuple(d["val_suites"])
        if isinstance(graph.get("categories"), list):
            graph["categories"] = tuple(graph["categories"])
        algo = d.pop("algo", {})
        if not isinstance(algo, dict):
            raise SettingError("algo", f"expected a mapping of settings, got {algo!r}")
        return RunConfig(
            detector=detector_config(d.pop("detector", None)),
            policy=PolicyConfig(**settings_of(PolicyConfig, d.pop("policy", {}), "policy.")),
            algo=algo_config(algo),
            graph=ZoneSettings(**graph),
            lowlevel=LowLevelConfig(
                **settings_of(LowLevelConfig, d.pop("lowlevel", {}), "lowlevel.")
            ),
            **d,
        )


def detector_config(d: dict[str, Any] | None) -> DetectorConfig:
    """A ``DetectorConfig`` from ``asdict``'s form (``config.json``, a checkpoint's config);
    None (written before the field existed) is the exact detector. A bad key is a
    ``SettingError`` naming it (``detector.noise.recal``)."""
    if d is None:
        return DetectorConfig()
    d = dict(settings_of(DetectorConfig, d, "detector."))
    noise = d.pop("noise", None)
    if noise is not None:
        noise = NoiseModel(**settings_of(NoiseModel, noise, "detector.noise."))
    return DetectorConfig(noise=noise, **d)


#: RunConfig fields composed from their own config node (RunConfig field -> node of
#: conf/train.yaml); every other field is a plain top-level key of conf/train.yaml.
GROUP_FIELDS = {
    "suite": "suite",
    "policy": "model",
    "algo": "algo",
    "graph": "zones",
    "lowlevel": "lowlevel",
    "detector": "detector",
}


def plain_fields() -> tuple[str, ...]:
    """The RunConfig fields that are plain top-level keys of conf/train.yaml (in order): the
    one list the CLI reads, so a new setting is a new field here (and its documented line in
    train.yaml, which ``tests/test_configs.py`` checks against the field's default)."""
    return tuple(f.name for f in fields(RunConfig) if f.name not in GROUP_FIELDS)


#: Ranges of the run's own settings (types come from the annotations).
RUN_RULES = {
    "name": non_empty,
    "out_dir": non_empty,
    "seed": at_least(0),
    "suite": non_empty,
    "init_checkpoint": non_empty,
    "eval_every": at_least(1),
    "val_suites": non_empty,
    "val_episodes": at_least(1),
    "checkpoint_every": at_least(1),
    "log_every_episodes": at_least(1),
    "map_dropout": between(0, 1, high_open=True),
    "zone_variants": between(1, 16),
    "progress_reward": between(0, 100),
    "target_prior": one_of(TARGET_PRIORS),
    "walk_goal": one_of(WALK_GOALS),
    "numerics": one_of(NUMERICS),
}
