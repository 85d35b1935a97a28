"""Typed configuration of DDPG training, and its registration in Hydra's ConfigStore.

The task's own groups (env, reward, current, sse) come from `vessel_env.task.config`; this module adds
the agent, exploration, training, evaluation and logging groups and registers every group's
options, so `conf/config.yaml` only picks defaults. The default agent, `agent=ddpg`, is the paper's
DDPG (Martinsen & Lekkas 2018, §4: actor and critic 400-300 ReLU, gamma = 0.99, batch 64, Ornstein-Uhlenbeck
exploration) with searched learning rates, tau, n-step targets and OU sigma; `agent=paper` is the paper's
as printed (Adam lr 1e-4 / 1e-3, tau = 1e-3). What a task needs (its discount, budget and observation)
comes with `vessel=` and `path=` (`VESSEL_TASKS`, `curved_path`).
"""

from __future__ import annotations

import importlib.util
import math
from dataclasses import dataclass, field, fields
from enum import Enum
from typing import Any

import torch
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig, OmegaConf

from vessel_env.ships import mariner
from vessel_env.task.config import (
    MARINER_GAMMA,
    VESSEL_TASKS,
    CurrentConfig,
    CurrentKind,
    EnvConfig,
    PathConfig,
    PathKind,
    RewardConfig,
    RewardKind,
    SSEConfig,
    VesselConfig,
    VesselName,
    WavesConfig,
    WavesKind,
    WindConfig,
    WindKind,
    _enum,
    _require,
    _require_finite,
    check_current_below_ship_speed,
)
from vessel_env.task.guidance import GuidanceConfig, GuidanceKind, path_key

# the OU noise's sigma (rad/sqrt(s)) of agent=td3's preset: its search's best trial, which set it with
# the agent's keys (agent=td3 sets exploration.sigma beside the agent node; exploration.* overrides win)
TD3_EXPLORATION_SIGMA = 0.163

# the entropy target the SAC search ran with: -1 nats in rad on the Mariner's +-40 deg rudder, in nats per
# action normalised to [-1, 1] (SACConfig.target_entropy)
SEARCHED_TARGET_ENTROPY = -1.0 - math.log(mariner.DELTA_MAX)


@dataclass
class AgentConfig:
    """DDPG networks and optimisation: `agent=ddpg`, the default. The paper's networks (actor and critic
    400-300 ReLU), discount and batch (Martinsen & Lekkas 2018, §4), with the learning rates, tau,
    n-step targets and update rate of the best trial of the DDPG time study `ddpg_mariner_line_time`
    (objective=time_to_los, docs/learners/, 3 significant digits; tests/test_search.py checks them against
    docs/learners/studies.db) and, set beside the agent node, its OU sigma (DDPG_EXPLORATION_SIGMA).
    `agent=paper` is the paper's DDPG as printed."""

    actor_hidden: list[int] = field(default_factory=lambda: [400, 300])
    critic_hidden: list[int] = field(default_factory=lambda: [400, 300])  # action enters at the 2nd layer
    actor_lr: float = 8.24e-4  # the paper's: 1e-4
    critic_lr: float = 6.70e-4  # the paper's: 1e-3
    # soft target update rate (None only for agent=crossq, which has no targets); the paper's 1e-3
    # averages the last ~1000 updates, this the last ~30
    tau: float | None = 0.0347
    gamma: float = MARINER_GAMMA  # discount per control step (the paper's; vessel=tanker sets its own)
    batch_size: int = 64
    # n-step TD targets (TorchRL MultiStep); 1 is the paper's one-step DDPG target. With a slow target
    # network (the paper's tau = 1e-3, ~1/1000 per update) a 1-step value needs ~10^5 updates to see the
    # reward 50-100 steps ahead; n steps per backup shorten that n-fold (docs/reproduction.md)
    n_steps: int = 3
    # weight of mean(pre-tanh actor output^2) added to the actor's objective; 0 is the paper's DDPG.
    # Without it, Adam drives the bounded actor into tanh saturation (hard-over rudder) within ~2000
    # updates whenever dQ/da keeps one sign early in training; 0.01 keeps it out of saturation
    preactivation_penalty: float = 0.01
    # fixed input scaling of the observation [y_e m, y_e_dot m/s, psi_tilde rad, r rad/s, u m/s, v m/s];
    # with env.observe_rudder the rudder angle (7th entry) is scaled by the rudder limit, 40 deg
    observation_scale: list[float] = field(default_factory=lambda: [50.0, 5.0, 1.0, 0.01, 1.0, 1.0])
    # DDPG updates per collected frame. The paper updates once per environment step (1.0); the
    # default run does 1000 updates after each 16-ship episode (16,000 frames), 1/16: at 1.0 the
    # default run's frames would cost 16x the updates, and per update the two learn about as fast
    # (docs/training.md; agent=paper is the paper's setting)
    updates_per_frame: float = 0.0625

    def __post_init__(self) -> None:
        _require_finite(self, "agent")
        for key in ("actor_lr", "critic_lr"):
            _require(getattr(self, key) > 0, f"agent.{key}", "must be > 0", getattr(self, key))
        _require(self.tau is not None, "agent.tau", "must be set (the soft target update rate)", self.tau)
        _require(0 < self.tau <= 1, "agent.tau", "must be in (0, 1]", self.tau)
        _require(
            self.preactivation_penalty >= 0, "agent.preactivation_penalty", "must be >= 0", self.preactivation_penalty
        )
        _require(0 < self.gamma < 1, "agent.gamma", "must be in (0, 1)", self.gamma)
        _require(self.batch_size >= 1, "agent.batch_size", "must be >= 1", self.batch_size)
        _require(self.n_steps >= 1, "agent.n_steps", "must be >= 1", self.n_steps)
        _require(self.updates_per_frame >= 0, "agent.updates_per_frame", "must be >= 0", self.updates_per_frame)
        for key in ("actor_hidden", "critic_hidden"):
            sizes = getattr(self, key)
            _require(len(sizes) >= 1 and min(sizes) >= 1, f"agent.{key}", "must list positive layer sizes", sizes)
        _require(len(self.critic_hidden) >= 2, "agent.critic_hidden", "needs 2 layers or more", self.critic_hidden)
        _require(
            len(self.observation_scale) == 6 and min(self.observation_scale) > 0,
            "agent.observation_scale",
            "must hold 6 positive scales",
            self.observation_scale,
        )


@dataclass
class TD3Config(AgentConfig):
    """`agent=td3`: TD3 (Fujimoto et al. 2018) through TorchRL's TD3Loss: twin critics (the smaller
    target), target-policy smoothing, and the actor and the target networks updated once every
    `policy_delay` critic updates, plus DDPG's pre-tanh penalty (overrides.PenalisedTD3Loss; without
    it TD3's actor saturates as DDPG's does). The preset is the best trial of the search
    `td3_mariner_line` (docs/learners/, 3 significant digits; tests/test_search.py checks it against
    docs/learners/studies.db): learning rates, tau, batch, n-step targets, updates per frame, the
    policy delay (1: the search found no delay best), the smoothing noise, the penalty and, set beside
    it, the OU noise's sigma (TD3_EXPLORATION_SIGMA); the noise clip and the networks are TD3's and
    the project's."""

    actor_lr: float = 0.00023
    critic_lr: float = 0.00272
    tau: float | None = 0.0188
    batch_size: int = 256
    n_steps: int = 5
    # 500 updates after each 16-ship episode, as SAC's preset
    updates_per_frame: float = 0.03125
    preactivation_penalty: float = 0.1
    policy_noise: float = 0.337  # std of the target-policy smoothing noise, as a fraction of the rudder limit
    noise_clip: float = 0.5  # that noise is clipped to +-noise_clip, a fraction of the rudder limit
    policy_delay: int = 1  # critic updates per actor (and target) update

    def __post_init__(self) -> None:
        super().__post_init__()
        _require(self.policy_noise >= 0, "agent.policy_noise", "must be >= 0", self.policy_noise)
        _require(self.noise_clip >= 0, "agent.noise_clip", "must be >= 0", self.noise_clip)
        _require(self.policy_delay >= 1, "agent.policy_delay", "must be >= 1", self.policy_delay)


@dataclass
class SACConfig(AgentConfig):
    """`agent=sac`: soft actor-critic (Haarnoja et al. 2018, the v2 without a state-value network)
    through TorchRL's SACLoss: a ProbabilisticActor with a TanhNormal onto the rudder limits, twin
    critics and their soft-updated targets, and the entropy temperature alpha learned towards
    `target_entropy`. Explores by sampling its own policy (`exploration=auto` or `policy`); evaluates
    and exports the distribution's deterministic action, the rudder limit times tanh of the mean.
    The preset is the best trial of the search `sac_mariner_line` (docs/learners/, 3 significant
    digits; tests/test_search.py checks it against docs/learners/studies.db): learning rates, the
    initial temperature, tau, batch, n-step targets and updates per frame; the rest is TorchRL's
    `sota-implementations/sac` (alpha lr 3e-4, target entropy -1) and the project's networks."""

    actor_lr: float = 1.37e-4
    critic_lr: float = 1.12e-3
    tau: float | None = 1.52e-2
    alpha_init: float = 0.0374  # the entropy temperature at the start
    batch_size: int = 64
    n_steps: int = 10
    # 500 updates after each 16-ship episode: the search's best, at the low end of its range
    updates_per_frame: float = 0.03125
    alpha_lr: float = 3e-4  # Adam on log(alpha)
    # the entropy the temperature steers to, in nats per action normalised to [-1, 1]: the action is the
    # rudder angle in rad, so the loss is given this plus ln(half the rudder range) (builders.entropy_target),
    # the same share of every vessel's range. None: TorchRL's "auto", -dim(A), meant for actions in [-1, 1].
    # The preset -1 - ln(40 deg in rad) = -0.641 is the -1 nats in rad its search ran with on the Mariner
    target_entropy: float | None = SEARCHED_TARGET_ENTROPY
    scale_min: float = 1e-4  # lower bound of the Gaussian's std (pre-tanh), TorchRL's NormalParamExtractor's
    policy_delay: int = 1  # critic updates per actor (and temperature, and target) update
    preactivation_penalty: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        for key in ("alpha_init", "alpha_lr", "scale_min"):
            _require(getattr(self, key) > 0, f"agent.{key}", "must be > 0", getattr(self, key))
        _require(self.policy_delay >= 1, "agent.policy_delay", "must be >= 1", self.policy_delay)
        _require(
            self.preactivation_penalty == 0,
            "agent.preactivation_penalty",
            f"is the pre-tanh penalty of DDPG and TD3; {self.loss_name} has none, so it must be 0 here",
            self.preactivation_penalty,
        )

    loss_name = "SACLoss"


@dataclass
class CrossQConfig(SACConfig):
    """`agent=crossq`: CrossQ (Bhatt et al., ICLR 2024) through TorchRL's CrossQLoss: SAC without target
    networks, the critic normalising the current and the next state-action batch together with
    TorchRL's BatchRenorm1d after every hidden layer (the action joins the observation at the input),
    and the actor updated once every `policy_delay` critic updates. The defaults are the paper's
    (lr 1e-3, Adam beta1 0.5, policy delay 3) on this project's networks and batch; the actor has no
    normalisation (ours: the fused collection and the export stay plain)."""

    actor_lr: float = 1e-3
    critic_lr: float = 1e-3
    alpha_lr: float = 1e-3
    target_entropy: float | None = None  # the paper's -dim(A) on the normalised action
    tau: float | None = None  # no target networks
    policy_delay: int = 3
    adam_beta1: float = 0.5
    batch_renorm_momentum: float = 0.01
    # updates before BatchRenorm1d's running statistics take over from the batch's (plain batch norm before)
    batch_renorm_warmup: int = 10_000

    loss_name = "CrossQLoss"

    def __post_init__(self) -> None:
        if self.tau is not None:
            raise ValueError(f"agent.tau does not apply to agent=crossq (it has no target networks), got {self.tau!r}")
        self.tau = 1.0  # checked by the parent, then cleared: nothing soft-updates
        try:
            super().__post_init__()
        finally:
            self.tau = None
        _require(0 <= self.adam_beta1 < 1, "agent.adam_beta1", "must be in [0, 1)", self.adam_beta1)
        _require(
            0 < self.batch_renorm_momentum <= 1,
            "agent.batch_renorm_momentum",
            "must be in (0, 1]",
            self.batch_renorm_momentum,
        )
        _require(self.batch_renorm_warmup >= 0, "agent.batch_renorm_warmup", "must be >= 0", self.batch_renorm_warmup)


def samples_own_actions(agent: AgentConfig) -> bool:
    """Whether the agent explores by sampling its own stochastic policy (SAC, CrossQ), not with OU noise."""
    return isinstance(agent, SACConfig)


# the agent group's options by the keys only their schema has (a saved config does not name its agent)
AGENT_SCHEMAS = (
    ("crossq", "batch_renorm_warmup", CrossQConfig),
    ("sac", "alpha_init", SACConfig),
    ("td3", "policy_noise", TD3Config),
)


def saved_agent_schema(saved_agent: dict) -> tuple[str, type[AgentConfig]]:
    """The agent (its name and schema) a saved config's `agent` node was trained with."""
    return next(((name, cls) for name, key, cls in AGENT_SCHEMAS if key in saved_agent), ("ddpg", AgentConfig))


def agent_name(agent: AgentConfig) -> str:
    """The agent's algorithm: ddpg (agent=ddpg and agent=paper), td3, sac or crossq."""
    return next((name for name, _, cls in AGENT_SCHEMAS if type(agent) is cls), "ddpg")


class ExplorationKind(Enum):
    auto = "auto"  # the agent's own: OU noise for DDPG and TD3, the policy's sampling for SAC and CrossQ
    ou = "ou"  # Ornstein-Uhlenbeck noise on the deterministic actor's command
    policy = "policy"  # sampling the stochastic policy (SAC, CrossQ)


@dataclass
class ExplorationConfig:
    """Ornstein-Uhlenbeck noise on the rudder command, reset with each episode (DDPG, TD3); SAC and
    CrossQ explore by sampling their own policy and take none of these keys."""

    kind: ExplorationKind = ExplorationKind.auto
    theta: float = 0.15  # 1/s, mean reversion
    sigma: float = 0.2  # rad/sqrt(s); stationary std sigma / sqrt(2 theta) ~ 21 deg of rudder
    dt: float = 1.0  # s, the control interval
    eps_end: float = 0.2  # the noise is scaled from 1 down to this over annealing_frames
    # frames over which eps falls from 1 to eps_end; None: the run's own frames (iterations x ships x
    # steps per episode), so every run ends at eps_end whatever its length. A fixed 1e6 left the
    # default run (320k frames) at eps = 0.74, its rudder held at the rate limit on ~40 % of steps
    annealing_frames: int | None = None
    # multiplies sigma; None: the vessel's task's (VesselTask.exploration_scale: 0.25 on the container,
    # whose +-10 deg rudder the Mariner's noise would saturate; 1 elsewhere), resolved by Config
    sigma_scale: float | None = None

    def __post_init__(self) -> None:
        self.kind = _enum("exploration.kind", ExplorationKind, self.kind)
        _require_finite(self, "exploration")
        _require(self.theta > 0, "exploration.theta", "must be > 0", self.theta)
        _require(self.sigma >= 0, "exploration.sigma", "must be >= 0", self.sigma)
        _require(self.dt > 0, "exploration.dt", "must be > 0", self.dt)
        _require(0 <= self.eps_end <= 1, "exploration.eps_end", "must be in [0, 1]", self.eps_end)
        if self.annealing_frames is not None:
            _require(self.annealing_frames >= 1, "exploration.annealing_frames", "must be >= 1", self.annealing_frames)
        if self.sigma_scale is not None:
            scale = self.sigma_scale
            _require(scale > 0, "exploration.sigma_scale", "must be > 0 (or unset: the task's)", scale)


@dataclass
class TrainConfig:
    """The training loop. One iteration collects one episode of every ship, then updates."""

    device: str = "cpu"
    seed: int = 0
    # None: the task's budget, by vessel and path kind (VESSEL_TASKS: 12, the tanker's curved paths 24)
    iterations: int | None = None
    buffer_size: int = 1_000_000
    eval_interval: int = 5  # iterations between evaluations (and one at the end)
    checkpoint_interval: int = 5  # iterations between checkpoints (and one at the end)
    # torch intra-op threads; 0 keeps torch's default (one per core). One thread measured ~2.4x faster
    # than two on the 2-core CPU (26 s vs 11 s per default iteration): the ops are too small to share
    num_threads: int = 1
    # flush denormal floats to zero on the CPU (torch.set_flush_denormal, process-wide, from the start
    # of training): values below 1.2e-38 appear in the update as training goes on and x86 computes with
    # them ~100x slower; without this the update rate fell from ~300 to ~234 /s over the first 4
    # iterations (~200 /s by iteration 20), with it it stayed ~305 /s (docs/performance.md)
    flush_denormal: bool = True
    # torch.compile the DDPG loss, forward and backward (docs/performance.md); conf/config.yaml turns
    # it on for training runs
    compile_update: bool = False
    progress: bool = True
    # a run directory to continue, or "auto": continue this run's own directory if it holds a
    # checkpoint, else start (a restarted script, a requeued SLURM job; a requeued job, one with
    # SLURM_RESTART_COUNT > 0, does this without being asked)
    resume: str | None = None
    # a run directory whose final actor and critic (and their targets) start this run: transfer to
    # another vessel, path or current. Optimisers, replay buffer and counters start afresh; the action
    # bounds are this run's vessel's. The observation layout and network sizes must match.
    init_from: str | None = None
    # end the run at its first evaluation above the LOS bar, with a checkpoint and the exported actor
    # (the search's time-to-LOS objective; "train until it beats LOS"); the evaluations decide, so it
    # stops at an iteration that train.eval_interval divides
    stop_above_los: bool = False

    def __post_init__(self) -> None:
        _require_finite(self, "train")
        _require(_is_device(self.device), "train.device", "must be cpu, cuda or cuda:<index>", self.device)
        if self.iterations is not None:
            _require(
                self.iterations >= 1, "train.iterations", "must be >= 1 (or unset: the task's budget)", self.iterations
            )
        for key in ("eval_interval", "checkpoint_interval", "buffer_size"):
            _require(getattr(self, key) >= 1, f"train.{key}", "must be >= 1", getattr(self, key))
        _require(self.num_threads >= 0, "train.num_threads", "must be >= 0", self.num_threads)
        _require(0 <= self.seed < 2**63, "train.seed", "must be in [0, 2**63)", self.seed)
        _require(
            not (self.resume and self.resume != "auto" and self.init_from),
            "train.init_from",
            "cannot be combined with train.resume (a resumed run already has its weights)",
            self.init_from,
        )


class EvalActor(Enum):
    online = "online"  # the actor the optimiser steps
    # the Polyak average of the actor (rate agent.tau per actor update) that DDPG and TD3 keep as
    # their target actor: it averages the last ~1/tau updates, so one evaluation is not one draw of
    # the online actor's update-to-update swing
    target = "target"


@dataclass
class EvalConfig:
    """Deterministic evaluation on fixed scenarios (the same seed every time), of the actor `actor`
    names; that actor is also the one exported (actor/, actor_best/)."""

    num_envs: int = 16
    seed: int = 2018
    actor: EvalActor = EvalActor.online

    def __post_init__(self) -> None:
        _require_finite(self, "eval")
        _require(self.num_envs >= 1, "eval.num_envs", "must be >= 1", self.num_envs)


# TorchRL logger backends (torchrl.record.loggers.get_logger) and the package each needs
LOGGER_BACKENDS = {"": None, "csv": None, "tensorboard": "tensorboard", "wandb": "wandb", "mlflow": "mlflow"}


@dataclass
class LoggerConfig:
    rerun: bool = True  # write a .rrd recording of every evaluation
    rerun_ships: int = 4  # ships drawn per recording
    hull_every: int = 10  # draw the hull outline every n control steps
    # also send every metrics row to a TorchRL logger ("" = none; metrics.csv and learning_curve.png
    # are always written): csv, tensorboard, wandb or mlflow, under <run>/logs
    backend: str = ""
    # learning_curve.png (evaluation return vs frames, LOS): with a checkpoint after a new evaluation, and at the end
    learning_curve: bool = True

    def __post_init__(self) -> None:
        _require(
            self.backend in LOGGER_BACKENDS, "logger.backend", f"must be one of {list(LOGGER_BACKENDS)}", self.backend
        )
        package = LOGGER_BACKENDS[self.backend]
        if package is not None and importlib.util.find_spec(package) is None:
            raise ValueError(f"logger.backend={self.backend} needs the {package!r} package: pip install {package}")
        _require(self.rerun_ships >= 1, "logger.rerun_ships", "must be >= 1", self.rerun_ships)
        _require(self.hull_every >= 1, "logger.hull_every", "must be >= 1", self.hull_every)


# the OU noise's sigma (rad/sqrt(s)) of agent=ddpg: its time study's best trial, which set it with the
# agent's keys (agent=ddpg sets exploration.sigma beside the agent node; exploration.* overrides win)
DDPG_EXPLORATION_SIGMA = 0.294

# the paper's DDPG learning rates and target update rate (Martinsen & Lekkas 2018, §4)
PAPER_RATES = dict(actor_lr=1e-4, critic_lr=1e-3, tau=1e-3)


def paper_agent() -> AgentConfig:
    """`agent=paper`: the DDPG of the paper as printed: its learning rates and tau, 1-step TD targets,
    no pre-tanh penalty, one update per environment step (networks, gamma and batch as the default)."""
    return AgentConfig(**PAPER_RATES, n_steps=1, preactivation_penalty=0.0, updates_per_frame=1.0)


def paper_nstep_agent() -> AgentConfig:
    """`agent=paper_nstep`: the paper's DDPG (its learning rates and tau) with 10-step TD targets, the
    pre-tanh penalty and 1/16 update per frame; the committed reproduction (Table 1, the claims) was
    trained with it (pipelines/reproduce.py names it), and it was the default before agent=ddpg took the
    time study's settings."""
    return AgentConfig(**PAPER_RATES, n_steps=10, preactivation_penalty=0.01, updates_per_frame=0.0625)


# agent presets that were removed, with what replaced them: a config naming one is refused with this
# (`check_removed_choices`); runs saved with them keep their values (config_resolved.yaml) and still load
REMOVED_AGENTS = {
    "ddpg_fast": "agent=ddpg, which has its settings now (the time study's best trial)",
    "ddpg_tuned": "agent=ddpg (the time study's settings, above LOS on more seeds sooner; docs/learners.md)",
}


def check_removed_choices(choices: Any) -> None:
    """Refuse a config group option that was removed (Hydra's `runtime.choices`), naming its successor."""
    agent = (choices or {}).get("agent")
    if agent in REMOVED_AGENTS:
        raise ValueError(f"agent={agent} was removed: use {REMOVED_AGENTS[agent]} (CHANGELOG.md)")


@dataclass
class Config:
    env: EnvConfig = field(default_factory=EnvConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    current: CurrentConfig = field(default_factory=CurrentConfig)
    sse: SSEConfig = field(default_factory=SSEConfig)
    wind: WindConfig = field(default_factory=WindConfig)
    waves: WavesConfig = field(default_factory=WavesConfig)
    vessel: VesselConfig = field(default_factory=VesselConfig)
    guidance: GuidanceConfig = field(default_factory=GuidanceConfig)  # the LOS bar of the run
    agent: AgentConfig = field(default_factory=AgentConfig)
    exploration: ExplorationConfig = field(default_factory=ExplorationConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    logger: LoggerConfig = field(default_factory=LoggerConfig)

    def __post_init__(self) -> None:
        task = VESSEL_TASKS[self.vessel.name.value]
        if self.train.iterations is None:  # the task's budget on this vessel and path kind
            self.train.iterations = task.budget(self.env.path)
        if self.exploration.sigma_scale is None and not samples_own_actions(self.agent):  # the task's noise scale
            self.exploration.sigma_scale = task.exploration_scale


def curved_path() -> PathConfig:
    """`path=curved`: three legs of 4.5-5.5 km turning by 30-90 deg, corners rounded at 2 km radius.

    The radius is the tanker's: at its 10 deg rudder limit it turns at ~0.006 rad/s while slowing to
    ~3 m/s (MSS tanker.m, 70 rpm), so a 1 km arc at 8 m/s (0.008 rad/s) is beyond it."""
    return PathConfig(
        kind=PathKind.random_waypoints, turn_radius=2000.0, legs=3, leg_length_min=4500.0, leg_length_max=5500.0
    )


def all_disturbances() -> dict:
    """`disturbances=all`: MSS's drifting current about a mean of 0-2 m/s in any direction, a gusty wind
    of 0-20 m/s mean from any direction and a JONSWAP sea of Hs 0-4 m, T_p 8-12 s from any direction,
    each drawn per ship at each reset (the ranges the disturbance study trains and evaluates over)."""
    return {
        "guidance": {"disturbances": "all"},  # the bar: LOS tuned under the same disturbances
        "current": CurrentConfig(kind=CurrentKind.gauss_markov),
        "wind": WindConfig(kind=WindKind.gusty, speed_min=0.0, speed_max=20.0),
        "waves": WavesConfig(kind=WavesKind.jonswap, Hs_min=0.0, Hs_max=4.0, peak_period_min=8.0, peak_period_max=12.0),
    }


def register_configs() -> None:
    """Register the schema and every config group's options in Hydra's ConfigStore."""
    cs = ConfigStore.instance()
    cs.store(name="base_config", node=Config)
    cs.store(group="env", name="default", node=EnvConfig)
    cs.store(group="reward", name="boundary", node=RewardConfig(kind=RewardKind.boundary))
    cs.store(group="reward", name="gaussian", node=RewardConfig(kind=RewardKind.gaussian))
    cs.store(group="current", name="none", node=CurrentConfig(kind=CurrentKind.none))
    cs.store(group="current", name="fixed", node=CurrentConfig(kind=CurrentKind.fixed))
    cs.store(group="current", name="random", node=CurrentConfig(kind=CurrentKind.random))
    cs.store(group="current", name="gauss_markov", node=CurrentConfig(kind=CurrentKind.gauss_markov))
    # `vessel=...` picks the ship and sets its task (start distribution, corridor, episode length and the
    # learner's discount: VESSEL_TASKS; its budget is resolved with the path kind, Config), so these
    # options write three packages; they come after `agent` in the defaults lists (conf/config.yaml)
    for name in VesselName:
        task = VESSEL_TASKS[name.value]
        node = {"vessel": VesselConfig(name=name), "env": task.env_values(), "agent": {"gamma": task.gamma}}
        cs.store(group="vessel", name=name.value, node=node, package="_global_")
    # `path=...` sets env.path: random straight lines (the paper's training), or random curved paths
    # with the path ahead observed (env.observe_path_preview: a ship that turns onto an arc more slowly
    # than it comes, the tanker, cannot follow it unseen; the bar is then the previewing LOS as well)
    cs.store(group="path", name="line", node={"env": {"path": PathConfig()}}, package="_global_")
    curved = {"env": {"path": curved_path(), "observe_path_preview": True}}
    cs.store(group="path", name="curved", node=curved, package="_global_")
    cs.store(group="guidance", name="tuned", node=GuidanceConfig(kind=GuidanceKind.tuned))
    cs.store(group="guidance", name="paper", node=GuidanceConfig(kind=GuidanceKind.paper))
    cs.store(group="sse", name="off", node=SSEConfig(enabled=False))
    cs.store(group="wind", name="none", node=WindConfig(kind=WindKind.none))
    cs.store(group="wind", name="constant", node=WindConfig(kind=WindKind.constant))
    cs.store(group="wind", name="gusty", node=WindConfig(kind=WindKind.gusty))
    cs.store(group="waves", name="none", node=WavesConfig(kind=WavesKind.none))
    cs.store(group="waves", name="jonswap", node=WavesConfig(kind=WavesKind.jonswap))
    # `disturbances=...` sets current, wind and waves together (after their groups in the defaults lists):
    # calm leaves them as chosen; all draws every ship a drifting current, a gusty wind and a sea at each reset
    cs.store(group="disturbances", name="calm", node={}, package="_global_")
    cs.store(group="disturbances", name="all", node=all_disturbances(), package="_global_")
    cs.store(group="sse", name="integral", node=SSEConfig(enabled=True))
    # agent=ddpg writes two packages: its agent node and its OU sigma (after `exploration` in the defaults
    # lists, so an exploration option does not reset it; an exploration.sigma override still wins)
    ddpg = {"agent": AgentConfig(), "exploration": {"sigma": DDPG_EXPLORATION_SIGMA}}
    cs.store(group="agent", name="ddpg", node=ddpg, package="_global_")
    cs.store(group="agent", name="paper", node=paper_agent())
    cs.store(group="agent", name="paper_nstep", node=paper_nstep_agent())
    for removed in REMOVED_AGENTS:  # composes, so that check_removed_choices can name the successor
        cs.store(group="agent", name=removed, node=ddpg, package="_global_")
    # agent=td3 writes two packages: its agent node and its preset's OU sigma (after `exploration` in the
    # defaults lists, so an exploration option does not reset it; an exploration.sigma override still wins)
    td3 = {"agent": TD3Config(), "exploration": {"sigma": TD3_EXPLORATION_SIGMA}}
    cs.store(group="agent", name="td3", node=td3, package="_global_")
    cs.store(group="agent", name="sac", node=SACConfig)
    cs.store(group="agent", name="crossq", node=CrossQConfig)
    cs.store(group="exploration", name="auto", node=ExplorationConfig)
    cs.store(group="exploration", name="ou", node=ExplorationConfig(kind=ExplorationKind.ou))
    cs.store(group="exploration", name="policy", node=ExplorationConfig(kind=ExplorationKind.policy))
    cs.store(group="train", name="default", node=TrainConfig)
    cs.store(group="eval", name="default", node=EvalConfig)
    cs.store(group="logger", name="default", node=LoggerConfig)
    cs.store(group="logger", name="none", node=LoggerConfig(rerun=False))


def to_config(cfg: DictConfig | Config | Any) -> Config:
    """A composed Hydra config as typed objects; every `__post_init__` check runs here."""
    if isinstance(cfg, Config):
        obj = cfg
    else:
        obj = OmegaConf.to_object(cfg)
        if not isinstance(obj, Config):
            raise TypeError(f"expected a config built on the 'base_config' schema, got {type(obj).__name__}")
        # `+group.key=value` forces a key into a typed node; to_object would drop it silently
        structured = _leaf_keys(OmegaConf.to_container(OmegaConf.structured(obj)))
        unknown = _leaf_keys(OmegaConf.to_container(cfg)) - structured
        if unknown:
            raise KeyError(f"unknown config key(s): {', '.join(sorted(unknown))}")
    check_exploration(obj.agent, obj.exploration)
    check_eval_actor(obj.agent, obj.eval)
    mariner = obj.vessel.name == VesselName.mariner
    _require(
        mariner or obj.env.U0 == EnvConfig().U0,
        "env.U0",
        f"is the Mariner's speed; the {obj.vessel.name.value}'s follows vessel.shaft_rpm (leave env.U0 unset)",
        obj.env.U0,
    )
    check_current_below_ship_speed(obj.env, obj.current, None if mariner else obj.vessel.nominal_speed(obj.env.U0))
    obj.guidance.los_config(obj.vessel.name.value, path_key(obj.env.path))  # a tuned entry exists, gains valid
    return obj


def has_target_actor(agent: AgentConfig) -> bool:
    """Whether the agent's loss keeps a target actor, a Polyak average of its actor (DDPG, TD3)."""
    return agent_name(agent) in ("ddpg", "td3")


def check_eval_actor(agent: AgentConfig, evaluation: EvalConfig) -> None:
    """eval.actor=target needs an agent with a target actor."""
    if evaluation.actor == EvalActor.target and not has_target_actor(agent):
        raise ValueError(
            f"agent={agent_name(agent)} keeps no target actor (only target critics, or none); eval.actor=target "
            "does not apply to it: use eval.actor=online"
        )


def check_exploration(agent: AgentConfig, exploration: ExplorationConfig) -> None:
    """The exploration fits the agent: OU noise for a deterministic actor, the policy's own sampling for
    a stochastic one; `auto` picks it. A stochastic agent takes no OU key."""
    name, own = agent_name(agent), samples_own_actions(agent)
    if exploration.kind == ExplorationKind.ou and own:
        raise ValueError(
            f"agent={name} explores by sampling its own policy; exploration=ou (OU noise) does not apply to it: "
            "use exploration=auto or exploration=policy"
        )
    if exploration.kind == ExplorationKind.policy and not own:
        raise ValueError(
            f"agent={name} has a deterministic actor with nothing to sample; exploration=policy does not apply to "
            "it: use exploration=auto or exploration=ou"
        )
    if own:
        default = ExplorationConfig(kind=exploration.kind)
        changed = [f.name for f in fields(exploration) if getattr(exploration, f.name) != getattr(default, f.name)]
        if changed:
            keys = ", ".join(f"exploration.{key}" for key in changed)
            raise ValueError(f"{keys}: OU noise settings, which do not apply to agent={name} (it samples its policy)")


def frames_per_iteration(cfg: Config) -> int:
    """One episode of every ship: num_envs x control steps per episode."""
    return cfg.env.num_envs * cfg.env.steps_per_episode


def updates_per_iteration(cfg: Config) -> int:
    """DDPG updates after each iteration's collection: agent.updates_per_frame x its frames."""
    return round(cfg.agent.updates_per_frame * frames_per_iteration(cfg))


def annealing_frames(cfg: Config) -> int:
    """Frames over which the exploration noise anneals: exploration.annealing_frames, or by default the
    task's share of the run's frames (VesselTask.annealing_share: the whole run but on the tanker's
    curved paths, where the first half)."""
    given = cfg.exploration.annealing_frames
    if given is not None:
        return given
    share = VESSEL_TASKS[cfg.vessel.name.value].annealing_share(cfg.env.path)
    return round(share * cfg.train.iterations * frames_per_iteration(cfg))


def _is_device(name: str) -> bool:
    """Whether torch reads `name` as a CPU or CUDA device (cpu, cuda, cuda:1; not cuda:abc)."""
    try:
        return torch.device(name).type in ("cpu", "cuda")
    except (RuntimeError, ValueError):
        return False


def _leaf_keys(node: Any, prefix: str = "") -> set[str]:
    if not isinstance(node, dict):
        return {prefix}
    return set().union(*(_leaf_keys(v, f"{prefix}{k}.") for k, v in node.items())) if node else {prefix}
