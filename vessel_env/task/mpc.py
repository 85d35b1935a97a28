"""Model predictive control on the true ship model, as a TensorDict policy beside LOS / ILOS / PLOS.

Every `block` seconds each ship re-plans its rudder over the next `horizon` seconds, ascending the
smooth surrogate of the reward with Adam through the vessel's own model (`vessel_env.task.planning`),
warm started from the previous plan shifted by one block (cold, with `first_iterations`, at an
episode's start). The predictions are pre-stabilised (Rossiter's closed-loop paradigm): the plan is a
correction per block, delta_max * tanh(z), added to the commands of a feedback controller, the vessel's tuned LOS
(`feedback`), which acts inside the prediction as it would on the ship, so a plan that changes an
early command is not carried open loop to the horizon, and the zero plan is the LOS's own. The
command applied is the feedback's on the measured state plus the plan's correction for the block.
With `feedback=none` the plan is open loop: delta_max * tanh(z) per block. The model is the env's,
integrated at `sub_step` (coarser than the env's 0.1 s makes each plan cheaper; the plant stays the
env).

The current the plan assumes is either the true one (`current=known`, read from the env's state:
clairvoyant about the current, not about anything else) or an online estimate (`current=estimated`,
what a learner faces): after each step the model's one-step prediction from the previous state and
command is compared with the measured state, and the NED current (north, east) moves by a damped
Gauss-Newton step on the prediction error of (u, v, r), its Jacobian by central differences
(`observer_gain`, 0..1). In calm water the estimate stays near zero.

The controller state lives in the TensorDict under ("mpc", ...): the plan z (B, n_blocks), the
steps since it was made, the current estimate and the previous state and command, cleared where
`is_init` is set; the feedback's own state under ("los", ...), as when it steers alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from vessel_env.task.guidance import GuidanceConfig
from vessel_env.task.planning import Surrogate, model_params, optimise_commands, plan_start, rollout
from vessel_env.task.sse import episode_starts


class CurrentKnowledge(StrEnum):
    known = "known"  # the env's true current
    estimated = "estimated"  # an online estimate from the model's prediction error


@dataclass
class MPCConfig:
    """`controller=mpc`: the receding-horizon plan, its optimiser and what it knows of the current."""

    horizon: float = 120.0  # s, the plan's length
    block: float = 5.0  # s, a command is held over a block; the plan is re-made every block
    iterations: int = 5  # Adam steps per re-plan (warm started)
    first_iterations: int = 30  # Adam steps of the first plan of an episode (cold)
    lr: float = 0.05  # Adam's step on z (the correction delta_max * tanh(z), or open loop the command)
    # what a plan pays per control step for a correction of the full rudder range (effort * tanh(z)^2),
    # against a reward of at most 1: corrections where they pay, the feedback's commands elsewhere
    effort: float = 0.1
    sub_step: float = 0.5  # s, the model's RK4 step inside the plan
    current: CurrentKnowledge = CurrentKnowledge.estimated
    # the feedback the predictions are pre-stabilised with: the vessel's tuned "los", "ilos" or "plos"
    # (curved paths) for its path kind, or "none" (open loop)
    feedback: str = "los"
    observer_gain: float = 0.5  # the share of a Gauss-Newton step the current estimate takes per step
    surrogate: Surrogate = field(default_factory=Surrogate)  # the cost's weights
    compile: bool = True  # the compiled control step, forward and backward

    def __post_init__(self) -> None:
        if isinstance(self.surrogate, dict):
            self.surrogate = Surrogate(**self.surrogate)
        try:
            self.current = CurrentKnowledge(self.current)
        except ValueError:
            raise ValueError(
                f"mpc.current must be one of {[k.value for k in CurrentKnowledge]}, got {self.current!r}"
            ) from None
        for key in ("horizon", "block", "lr", "sub_step", "observer_gain"):
            value = getattr(self, key)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"mpc.{key} must be finite and > 0, got {value!r}")
        if self.feedback not in ("los", "ilos", "plos", "none"):
            raise ValueError(f"mpc.feedback must be one of los, ilos, plos, none, got {self.feedback!r}")
        if self.observer_gain > 1:
            raise ValueError(f"mpc.observer_gain must be in (0, 1], got {self.observer_gain!r}")
        if self.block > self.horizon:
            raise ValueError(f"mpc.block ({self.block} s) must not exceed mpc.horizon ({self.horizon} s)")
        if not (math.isfinite(self.effort) and self.effort >= 0):
            raise ValueError(f"mpc.effort must be finite and >= 0, got {self.effort!r}")
        for key in ("iterations", "first_iterations"):
            value = getattr(self, key)
            if not (isinstance(value, int) and value >= 0):
                raise ValueError(f"mpc.{key} must be an integer >= 0, got {value!r}")


class MPCController(TensorDictModuleBase):
    """MPC for the ships of `env` (a `ShipPathEnv`); writes "action". `weights` (B, 3) scores each ship
    on its own mix of the reward terms (as `planning.rollout`), else the env's reward."""

    def __init__(self, env, cfg: MPCConfig, weights: torch.Tensor | None = None) -> None:
        super().__init__()
        env = getattr(env, "base_env", env)  # the ship env behind its InitTracker
        p = env._control_step_params
        h, episode = p.control_interval, env.env_cfg.episode_length
        if cfg.horizon > episode:
            raise ValueError(f"mpc.horizon must not exceed the episode ({episode} s), got {cfg.horizon!r}")
        for key in ("horizon", "block"):
            n = getattr(cfg, key) / h
            if abs(n - round(n)) > 1e-9:
                raise ValueError(f"mpc.{key} must be a whole number of control intervals ({h} s), got {n * h!r}")
        self.env, self.cfg = env, cfg
        self.weights = None if weights is None else weights.to(device=env.device, dtype=env.dtype)
        self.model = model_params(p, cfg.sub_step)
        self.block_steps = round(cfg.block / h)
        self.n_blocks = math.ceil(cfg.horizon / cfg.block)
        self.steps = round(cfg.horizon / h)
        self.delta_max = env.vessel.delta_max
        self.feedback = None
        if cfg.feedback != "none":
            if cfg.feedback == "plos" and not env.curved:
                raise ValueError(
                    "mpc.feedback=plos needs a curved path (a straight-line path has no pieces to preview)"
                )
            path = "curved" if env.curved else "line"
            self.feedback = GuidanceConfig().policy(env.vessel.name, path, h, cfg.feedback)
        self.in_keys = ["observation", "is_init"]
        self.out_keys = ["action", ("mpc", "z"), ("mpc", "age"), ("mpc", "current_north"), ("mpc", "current_east")]

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        env, cfg = self.env, self.cfg
        B = td.batch_size[0]
        dtype, device = td.get("t").dtype, td.get("t").device
        fresh = episode_starts(td, self).reshape(B)
        zeros = torch.zeros(B, dtype=dtype, device=device)
        z = td.get(("mpc", "z"), torch.zeros(B, self.n_blocks, dtype=dtype, device=device))
        age = td.get(("mpc", "age"), torch.zeros(B, dtype=torch.long, device=device))
        north = torch.where(fresh, zeros, td.get(("mpc", "current_north"), zeros))
        east = torch.where(fresh, zeros, td.get(("mpc", "current_east"), zeros))
        start = plan_start(env, td)
        if cfg.current == CurrentKnowledge.estimated:
            previous = td.get(("mpc", "previous_state"), None)
            if previous is not None:
                north, east = self._observe(td, start, previous, north, east, fresh)
            V_c, beta_c = torch.hypot(north, east), torch.atan2(east, north)
            start = start._replace(V_c=V_c, beta_c=beta_c)
        if bool(fresh.any()) or bool((age >= self.block_steps).any()):
            cold = bool(fresh.any())
            shifted = torch.cat([z[:, 1:], z[:, -1:]], -1)
            z0 = torch.where(fresh.unsqueeze(-1), torch.zeros_like(z), shifted)
            plan = optimise_commands(
                self.model,
                start,
                z0,
                self.delta_max,
                steps=self.steps,
                iterations=cfg.first_iterations if cold else cfg.iterations,
                lr=cfg.lr,
                surrogate=cfg.surrogate,
                block=self.block_steps,
                compiled=cfg.compile,
                weights=self.weights,
                feedback=self.feedback,
                first=td,
                effort=cfg.effort,
                label=f"mpc at t = {float(td.get('t').max()):.0f} s",
            )
            z, age = plan.z, torch.zeros_like(age)
        if self.feedback is None:
            ui = self.delta_max * torch.tanh(z[:, 0])
        else:  # the feedback on the measured state (its own state moves on as it would steering alone)
            wanted = self.feedback(td).get("action").squeeze(-1) + self.delta_max * torch.tanh(z[:, 0])
            ui = wanted.clamp(-self.delta_max, self.delta_max)
        td.set("action", ui.unsqueeze(-1))
        td.set(("mpc", "z"), z)
        td.set(("mpc", "age"), age + 1)
        td.set(("mpc", "current_north"), north)
        td.set(("mpc", "current_east"), east)
        if cfg.current == CurrentKnowledge.estimated:
            td.set(("mpc", "previous_state"), torch.stack(list(start.ship), -1))
            td.set(("mpc", "previous_command"), ui)
        return td

    @torch.no_grad()
    def _observe(self, td, start, previous, north, east, fresh):
        """The current estimate after one damped Gauss-Newton step on the one-step prediction error."""
        env = self.env
        ship0 = env.state_type(*previous.unbind(-1))
        ui = td.get(("mpc", "previous_command"))
        measured = torch.stack([start.ship.u, start.ship.v, start.ship.r], -1)
        scale = torch.tensor([1.0, 1.0, 100.0], dtype=measured.dtype, device=measured.device)  # r in rad/s against m/s

        def predicted(n, e):
            V, beta = torch.hypot(n, e), torch.atan2(e, n)
            s = start._replace(ship=ship0, V_c=V, beta_c=beta, wp_index=start.wp_index, t=start.t * 0)
            end = rollout(self.model, s, ui.unsqueeze(-1), self.delta_max, compiled=self.cfg.compile, raw=True).end
            return torch.stack([end.ship.u, end.ship.v, end.ship.r], -1)

        eps = 1e-3
        residual = (measured - predicted(north, east)) * scale
        J = torch.stack(
            [
                (predicted(north + eps, east) - predicted(north - eps, east)) * scale / (2 * eps),
                (predicted(north, east + eps) - predicted(north, east - eps)) * scale / (2 * eps),
            ],
            -1,
        )  # (B, 3, 2)
        JtJ = J.transpose(-1, -2) @ J + 1e-9 * torch.eye(2, dtype=J.dtype, device=J.device)
        step = torch.linalg.solve(JtJ, (J.transpose(-1, -2) @ residual.unsqueeze(-1))).squeeze(-1)
        north = north + self.cfg.observer_gain * step[:, 0]
        east = east + self.cfg.observer_gain * step[:, 1]
        keep = ~fresh
        return torch.where(keep, north, 0.0), torch.where(keep, east, 0.0)
