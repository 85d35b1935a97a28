"""Builders of the agent from TorchRL parts (after TorchRL's `sota-implementations/ddpg` and `td3`).

make_env            batched ShipPathEnv + InitTracker (OU noise resets on `is_init`)
make_actor          observation scale -> MLP -> TanhModule bounded by the action spec (DDPG, TD3), or
                    -> (loc, scale) -> ProbabilisticActor with a TanhNormal onto the bounds (SAC, CrossQ)
                    (ReLU: nn.ReLU, or CompiledReLU for a compiled update)
make_critic         ValueOperator on (observation, action), action entering at layer 2; CrossQ's:
                    (observation, action) at the input, BatchRenorm1d after every hidden layer
make_exploration    actor + OrnsteinUhlenbeckProcessModule (eps annealed in closed form)
make_collector      FusedCollector: actor + OU + env control step, one compiled call per step
make_loss           DDPGLoss (delayed actor and value; + pre-tanh penalty), TD3Loss (twin critics,
                    target-policy smoothing), SACLoss or CrossQLoss (learned entropy temperature), a TD(0)
                    target, + SoftUpdate (one fused lerp; CrossQ has no target networks)
make_multistep      TorchRL's MultiStep postproc for n-step targets (n = 1: none, the paper's DDPG)
make_replay_buffer  TensorDictReplayBuffer on LazyTensorStorage, storing only the loss's keys
make_optimizers     Adam (fused kernels) for actor and critic, and for SAC's and CrossQ's temperature
make_agent          all of the above that learns: actor, critic, loss (compiled if asked), optimisers
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import torch
from tensordict import TensorDictBase
from tensordict.nn import InteractionType, NormalParamExtractor, TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import InitTracker, TransformedEnv
from torchrl.modules import (
    MLP,
    DdpgMlpQNet,
    OrnsteinUhlenbeckProcessModule,
    ProbabilisticActor,
    TanhModule,
    TanhNormal,
    ValueOperator,
)
from torchrl.modules.models.batchrenorm import BatchRenorm1d
from torchrl.modules.models.models import ddpg_init_last_layer
from torchrl.objectives import CrossQLoss, DDPGLoss, SACLoss, SoftUpdate, TD3Loss, ValueEstimators

from vessel_env.compiling import compile_or_eager
from vessel_env.ships.mariner import DELTA_MAX
from vessel_env.task.env import (
    NEXT_CURVATURE_OBSERVATION,
    PIECE_REMAINING_OBSERVATION,
    PREVIOUS_ACTION_OBSERVATION,
    RUDDER_OBSERVATION,
    YAW_RATE_OBSERVATION,
    ShipPathEnv,
    observed_extras,
)
from vessel_env.training.collection import FusedCollector
from vessel_env.training.config import (
    AgentConfig,
    Config,
    CrossQConfig,
    ExplorationConfig,
    SACConfig,
    TD3Config,
    samples_own_actions,
)
from vessel_env.training.overrides import (
    AnnealedOU,
    CompiledReLU,
    FusedSoftUpdate,
    NStepTargets,
    PenalisedDDPGLoss,
    PenalisedTD3Loss,
)

# what the loss reads from a transition; nothing else is stored
REPLAY_KEYS = (
    "observation",
    "action",
    ("next", "observation"),
    ("next", "reward"),
    ("next", "done"),
    ("next", "terminated"),
)
# with n-step targets, the number of steps to the bootstrap observation (TD0 uses gamma ** it)
MULTISTEP_KEYS = ("steps_to_next_obs",)


class ObservationScale(nn.Module):
    """Divides the raw observation by fixed scales, so the network sees O(1) inputs."""

    def __init__(self, scale: list[float]) -> None:
        super().__init__()
        self.register_buffer("scale", torch.tensor(scale, dtype=torch.float32))

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return observation / self.scale.to(observation.dtype)


def activation_class(compile_update: bool) -> type[nn.ReLU]:
    """The networks' ReLU: CompiledReLU when the update is compiled, else nn.ReLU."""
    return CompiledReLU if compile_update else nn.ReLU


PREVIEW_DISTANCE_SCALE = 1000.0  # m: the path preview's distance in km, its curvature per km


def observation_scale(agent: AgentConfig, extras: tuple[str, ...] = ()) -> list[float]:
    """The networks' input scales: agent.observation_scale for eq. 10's six entries, then per optional
    entry (`task.env.observed_extras`) the rudder limit for an observed rudder or previous command,
    psi_tilde_dot's scale for the yaw rate, and for the path preview 1 km (its distance) and 1/km (its
    curvature: a 2 km arc reads 0.5)."""
    per_entry = {
        RUDDER_OBSERVATION: DELTA_MAX,
        PREVIOUS_ACTION_OBSERVATION: DELTA_MAX,
        YAW_RATE_OBSERVATION: agent.observation_scale[3],
        PIECE_REMAINING_OBSERVATION: PREVIEW_DISTANCE_SCALE,
        NEXT_CURVATURE_OBSERVATION: 1.0 / PREVIEW_DISTANCE_SCALE,
    }
    return list(agent.observation_scale) + [per_entry[name] for name in extras]


class ScaledQNet(nn.Module):
    """DDPG critic Q(s, a) of Lillicrap et al. (2016): the action joins at the second layer."""

    def __init__(
        self,
        agent: AgentConfig,
        activation: type[nn.Module] = nn.ReLU,
        extras: tuple[str, ...] = (),
    ) -> None:
        super().__init__()
        self.scale = ObservationScale(observation_scale(agent, extras))
        self.q = DdpgMlpQNet(
            mlp_net_kwargs_net1={"out_features": agent.critic_hidden[0], "activation_class": activation},
            mlp_net_kwargs_net2={"num_cells": agent.critic_hidden[1:], "activation_class": activation},
        )

    def forward(self, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self.q(self.scale(observation), action)


class NormalisedQNet(nn.Module):
    """CrossQ's critic Q(s, a) (Bhatt et al. 2024): observation and action at the input, TorchRL's
    BatchRenorm1d after every hidden layer's linear map (before its ReLU)."""

    def __init__(
        self,
        agent: CrossQConfig,
        activation: type[nn.Module] = nn.ReLU,
        extras: tuple[str, ...] = (),
    ) -> None:
        super().__init__()
        self.scale = ObservationScale(observation_scale(agent, extras))
        norm = {"momentum": agent.batch_renorm_momentum, "warmup_steps": agent.batch_renorm_warmup}
        self.q = MLP(
            in_features=self.scale.scale.numel() + 1,
            out_features=1,
            num_cells=agent.critic_hidden,
            activation_class=activation,
            norm_class=BatchRenorm1d,
            norm_kwargs=[{"num_features": n, **norm} for n in agent.critic_hidden],
        )

    def forward(self, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self.q(self.scale(observation), action)


class GaussianPolicyNet(nn.Module):
    """SAC's and CrossQ's actor network: raw observation -> (loc, scale) of the pre-tanh Gaussian."""

    def __init__(self, scale: list[float], agent: SACConfig, activation: type[nn.Module] = nn.ReLU) -> None:
        super().__init__()
        self.scale = ObservationScale(scale)
        self.mlp = MLP(
            in_features=len(scale), out_features=2, num_cells=agent.actor_hidden, activation_class=activation
        )
        self.params = NormalParamExtractor(scale_lb=agent.scale_min)  # scale: biased softplus, 1 at 0

    def forward(self, observation: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.params(self.mlp(self.scale(observation)))


class MeanOf(nn.Module):
    """The pre-tanh mean of a GaussianPolicyNet: the deterministic action before the bound map."""

    def __init__(self, net: GaussianPolicyNet) -> None:
        super().__init__()
        self.net = net

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return self.net(observation)[0]


def make_env(cfg: Config, *, num_envs: int | None = None, seed: int | None = None) -> TransformedEnv:
    """The batched training (or evaluation) env on the configured device."""
    env_cfg = cfg.env
    if num_envs is not None and num_envs != env_cfg.num_envs:
        env_cfg = type(env_cfg)(**{**vars(env_cfg), "num_envs": num_envs})
    base = ShipPathEnv(
        env_cfg,
        cfg.reward,
        cfg.current,
        cfg.sse,
        vessel=cfg.vessel,
        wind=cfg.wind,
        waves=cfg.waves,
        device=cfg.train.device,
        seed=cfg.train.seed if seed is None else seed,
    )
    return TransformedEnv(base, InitTracker())


def make_actor(
    agent: AgentConfig,
    action_spec,
    device: str | torch.device,
    activation: type[nn.Module] = nn.ReLU,
    extras: tuple[str, ...] = (),
) -> TensorDictSequential:
    """The actor on the observation of eq. 10 and the optional entries `extras` (`observed_extras`)."""
    scale = observation_scale(agent, extras)
    if samples_own_actions(agent):
        return _make_stochastic_actor(agent, scale, action_spec, device, activation)
    mlp = MLP(in_features=len(scale), out_features=1, num_cells=agent.actor_hidden, activation_class=activation)
    ddpg_init_last_layer(mlp, 3e-3)
    backbone = TensorDictModule(
        nn.Sequential(ObservationScale(scale), mlp),
        in_keys=["observation"],
        out_keys=["action_param"],
    )
    bound = TanhModule(in_keys=["action_param"], out_keys=["action"], spec=action_spec)
    return TensorDictSequential(backbone, bound).to(device)


def _make_stochastic_actor(agent: SACConfig, scale: list[float], action_spec, device, activation) -> ProbabilisticActor:
    """SAC's actor (TorchRL's `sota-implementations/sac`): a TanhNormal onto the action bounds; its
    deterministic action (evaluation, export) is the bound map of tanh(loc)."""
    low, high = (torch.as_tensor(b, device=device) for b in (action_spec.space.low, action_spec.space.high))
    module = TensorDictModule(
        GaussianPolicyNet(scale, agent, activation), in_keys=["observation"], out_keys=["loc", "scale"]
    )
    return ProbabilisticActor(
        module,
        in_keys=["loc", "scale"],
        spec=action_spec,
        distribution_class=TanhNormal,
        distribution_kwargs={"low": low, "high": high, "tanh_loc": False},
        default_interaction_type=InteractionType.DETERMINISTIC,
        return_log_prob=False,
    ).to(device)


def policy_net(actor: TensorDictSequential) -> GaussianPolicyNet:
    """A stochastic actor's network, observation -> (loc, scale)."""
    return actor.module[0].module


def actor_backbone(actor: TensorDictSequential) -> nn.Module:
    """The actor's plain module from raw observation to the pre-tanh deterministic action (scale -> MLP;
    for a stochastic actor the Gaussian's mean)."""
    if isinstance(actor, ProbabilisticActor):
        return MeanOf(policy_net(actor))
    return actor[0].module


def observation_size(backbone: nn.Module) -> int:
    """How many observation entries a network reads (its ObservationScale's)."""
    return next(m for m in backbone.modules() if isinstance(m, ObservationScale)).scale.numel()


def make_critic(
    agent: AgentConfig,
    device: str | torch.device,
    activation: type[nn.Module] = nn.ReLU,
    extras: tuple[str, ...] = (),
) -> ValueOperator:
    net = NormalisedQNet if isinstance(agent, CrossQConfig) else ScaledQNet
    q = net(agent, activation, extras)
    return ValueOperator(q, in_keys=["observation", "action"]).to(device)


def make_exploration(
    actor: TensorDictSequential, exploration: ExplorationConfig, action_spec, annealing_frames: int | None = None
) -> tuple[TensorDictSequential, OrnsteinUhlenbeckProcessModule]:
    """The collection policy (actor + OU noise) and the OU module, whose `step` anneals the noise.

    `annealing_frames` (the trainer passes `config.annealing_frames(cfg)`, the run's own frames by
    default) overrides `exploration.annealing_frames`; one of them must be given. The noise's sigma is
    exploration.sigma x exploration.sigma_scale (the vessel's task's, resolved by Config; unset: 1).
    """
    frames = annealing_frames if annealing_frames is not None else exploration.annealing_frames
    if frames is None:
        raise ValueError("make_exploration needs annealing_frames (exploration.annealing_frames is None)")
    ou = AnnealedOU(
        spec=action_spec,
        theta=exploration.theta,
        sigma=exploration.sigma * (1.0 if exploration.sigma_scale is None else exploration.sigma_scale),
        dt=exploration.dt,
        eps_init=1.0,
        eps_end=exploration.eps_end,
        annealing_num_steps=frames,
        device=action_spec.device,
    )
    return TensorDictSequential(actor, ou), ou


def make_collector(
    env, actor: TensorDictSequential, ou: OrnsteinUhlenbeckProcessModule | None, cfg: Config
) -> FusedCollector:
    """One episode of every ship per call, compiled with the env (`env.compile`): the actor with OU
    noise, or (`ou` None) a stochastic actor's own samples."""
    net = policy_net(actor) if ou is None else actor_backbone(actor)
    return FusedCollector(env, net, env.action_spec_unbatched, ou, compile=cfg.env.compile)


def entropy_target(agent: SACConfig, action_spec) -> float:
    """The entropy (nats) SAC's temperature steers the policy to, in the action's own units (rad).

    `agent.target_entropy` is per action normalised to [-1, 1] (None: -dim(A), TorchRL's "auto", which
    assumes such actions). The policy's TanhNormal maps [-1, 1] onto [low, high], which adds
    ln((high - low) / 2) per action to its entropy: without it, -1 nats asks a +-10 deg rudder
    (ln 0.175 = -1.75 for a uniform one) for more spread than it has, and the temperature grows without
    bound (the container's SAC runs did so, docs/learners.md)."""
    dims = action_spec.shape[-1]
    per_action = -float(dims) if agent.target_entropy is None else agent.target_entropy * dims
    high, low = (x.reshape(-1, dims)[0].double() for x in (action_spec.space.high, action_spec.space.low))
    return per_action + float(torch.log((high - low) / 2).sum())


def make_loss(actor, critic, agent: AgentConfig, action_spec) -> tuple[DDPGLoss | TD3Loss, SoftUpdate | None]:
    """The agent's TorchRL loss with a TD(0) target on the (n-step) batch, and its soft target update
    (None for CrossQ, which has no target networks)."""
    if isinstance(agent, SACConfig):
        entropy = entropy_target(agent, action_spec)
        kwargs = dict(num_qvalue_nets=2, loss_function="l2", alpha_init=agent.alpha_init, target_entropy=entropy)
        if isinstance(agent, CrossQConfig):
            loss = CrossQLoss(actor, critic, action_spec=action_spec, **kwargs)
        else:
            loss = SACLoss(actor, critic, action_spec=action_spec, delay_qvalue=True, **kwargs)
        loss.make_value_estimator(ValueEstimators.TD0, gamma=agent.gamma)
        return loss, (None if isinstance(agent, CrossQConfig) else FusedSoftUpdate(loss, tau=agent.tau))
    if isinstance(agent, TD3Config):
        limit = float(action_spec.space.high.abs().max())  # the noise settings are fractions of the rudder limit
        loss = PenalisedTD3Loss(
            actor,
            critic,
            action_spec=action_spec,
            num_qvalue_nets=2,
            policy_noise=agent.policy_noise * limit,
            noise_clip=agent.noise_clip * limit,
            loss_function="l2",
            delay_actor=True,
            delay_qvalue=True,
            preactivation_penalty=agent.preactivation_penalty,
        )
    else:
        loss = PenalisedDDPGLoss(
            actor,
            critic,
            delay_actor=True,
            delay_value=True,
            loss_function="l2",
            preactivation_penalty=agent.preactivation_penalty,
        )
    loss.make_value_estimator(ValueEstimators.TD0, gamma=agent.gamma)
    return loss, FusedSoftUpdate(loss, tau=agent.tau)


def make_multistep(agent: AgentConfig) -> NStepTargets | None:
    """The n-step postproc, or None for the paper's one-step TD target."""
    return NStepTargets(agent.gamma, agent.n_steps) if agent.n_steps > 1 else None


def critic_objective(loss_td: TensorDictBase) -> torch.Tensor:
    """The critic's loss: DDPGLoss's `loss_value`, the others' `loss_qvalue` (twin critics)."""
    value = loss_td.get("loss_value", None)
    return value if value is not None else loss_td["loss_qvalue"]


def ddpg_objective(loss_td: TensorDictBase) -> torch.Tensor:
    """The scalar to back-propagate: the actor and critic losses (and the pre-tanh penalty) only.

    DDPGLoss also returns `pred_value` (and `target_value`), with a gradient attached to the
    former: summing every key would add sum(Q) to the critic's objective.
    """
    objective = loss_td["loss_actor"] + critic_objective(loss_td)
    for extra in ("loss_preactivation", "loss_alpha"):  # DDPG's pre-tanh penalty, SAC's temperature loss
        term = loss_td.get(extra, None)
        objective = objective if term is None else objective + term
    return objective


def make_optimizers(loss, agent: AgentConfig) -> tuple[torch.optim.Adam, torch.optim.Adam, torch.optim.Adam | None]:
    """Adam for the actor, the critic(s) and, for SAC and CrossQ, log(alpha) (else None)."""
    actor_params = list(loss.actor_network_params.flatten_keys().values())
    critic = loss.value_network_params if isinstance(loss, DDPGLoss) else loss.qvalue_network_params
    critic_params = list(critic.flatten_keys().values())
    if samples_own_actions(agent):  # weights only: CrossQ's batch renorm statistics are buffers (one an integer)
        critic_params = [p for p in critic_params if isinstance(p, nn.Parameter)]
    betas = (getattr(agent, "adam_beta1", 0.9), 0.999)
    # fused Adam: one kernel over all parameters (the per-tensor loop costs ~5 ms per update on CPU)
    alpha = torch.optim.Adam([loss.log_alpha], lr=agent.alpha_lr, betas=betas) if samples_own_actions(agent) else None
    return (
        torch.optim.Adam(actor_params, lr=agent.actor_lr, betas=betas, fused=True),
        torch.optim.Adam(critic_params, lr=agent.critic_lr, betas=betas, fused=True),
        alpha,
    )


class Agent(NamedTuple):
    actor: TensorDictSequential
    critic: ValueOperator
    loss: PenalisedDDPGLoss | TD3Loss | SACLoss | CrossQLoss
    loss_fn: Callable  # the loss, or its torch.compile (`train.compile_update=true`)
    target_updater: SoftUpdate | None  # None: no target networks (CrossQ)
    opt_actor: torch.optim.Adam
    opt_critic: torch.optim.Adam
    opt_alpha: torch.optim.Adam | None  # the entropy temperature's (SAC, CrossQ)

    @property
    def optimizers(self) -> dict[str, torch.optim.Adam]:
        """The optimisers by checkpoint name."""
        named = {"opt_actor": self.opt_actor, "opt_critic": self.opt_critic, "opt_alpha": self.opt_alpha}
        return {name: opt for name, opt in named.items() if opt is not None}


def make_agent(cfg: Config, action_spec, fake_tensordict: TensorDictBase) -> Agent:
    """Actor, critic (its lazy first layer materialised on `fake_tensordict`), loss, optimisers.

    With `train.compile_update` the networks use CompiledReLU and `loss_fn` is torch.compile of the
    loss (forward and, through AOTAutograd, backward; 13-23 s to compile): the update then runs at
    the plain-PyTorch update's speed, ~1.7x the eager one at batch 64 on the 2-core CPU
    (benchmarks/train_throughput.py).
    """
    device, activation = cfg.train.device, activation_class(cfg.train.compile_update)
    extras = observed_extras(cfg.env)
    actor = make_actor(cfg.agent, action_spec, device, activation, extras)
    critic = make_critic(cfg.agent, device, activation, extras)
    with torch.no_grad():
        critic.eval()  # CrossQ's batch renorm: materialise without touching its running statistics
        critic(actor(fake_tensordict))
        critic.train()
    loss, target_updater = make_loss(actor, critic, cfg.agent, action_spec)
    # DDPGLoss resolves its in_keys lazily on first use; resolved before compiling, the first
    # compiled call does not change a guarded attribute, so the loss compiles once, not twice, and
    # each update checks one set of guards instead of failing one first (~0.1 ms per update)
    _ = loss.in_keys
    what = {PenalisedDDPGLoss: "the DDPG loss", PenalisedTD3Loss: "the TD3 loss"}.get(
        type(loss), f"the {type(loss).__name__}"
    )
    loss_fn = compile_or_eager(loss, what) if cfg.train.compile_update else loss
    return Agent(actor, critic, loss, loss_fn, target_updater, *make_optimizers(loss, cfg.agent))


def make_replay_buffer(size: int, device: str | torch.device, generator: torch.Generator) -> TensorDictReplayBuffer:
    """Uniform replay; sampling draws from `generator` (kept by the caller for checkpoints).

    No default batch size: the trainer always says how many transitions it draws (the batches of
    many updates at once), and a default differing from it makes TorchRL warn on every draw.
    """
    return TensorDictReplayBuffer(storage=LazyTensorStorage(size, device=device), generator=generator)
