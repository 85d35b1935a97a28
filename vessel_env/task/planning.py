"""Planning through the simulator: the episode as a differentiable function of the rudder commands.

The control step (`control_step`) is torch code, so a sequence of H commands maps to H rewards
through the true model with autograd. This module gives that map and a gradient-ascent optimiser
over it; `vessel_env.task.mpc` (receding horizon) and `vessel_env.study.optimum` (the whole episode,
the current known) are built on it.

    commands   open loop ui_k = delta_max * tanh(z_k) (rad), or closed loop (what makes a whole
               episode's gradient usable) a feedback controller's command plus delta_max * tanh(z_k),
               saturated; inside the rudder's limit by construction, the model rate-limits the rudder
    rollout    H control steps from a start state, the path switched as in the env, stopped where a
               ship leaves the corridor (later rewards masked, as an episode ends there)
    objective  a smooth surrogate of the reward, since the boundary reward and the heading gate are
               steps with no gradient (`surrogate_reward`), plus a wide Gaussian of y_e that pulls a
               ship far from the band; candidates are *scored* with the true reward only
    optimiser  Adam on z (optionally charged an effort), the best sequence per ship by true return kept

Only what is stationary over the plan is supported: a fixed current (known, or estimated by the
caller) and a steady wind. A drifting current or gusts draw noise the plan cannot know.

Shapes: a batch of B ships, commands (B, H). SI units, radians.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import partial
from typing import NamedTuple

import torch
from tensordict import TensorDict, TensorDictBase
from torch import Tensor

from vessel_env.task.control_step import StepParams, control_step
from vessel_env.task.env import PIECES_KEY, compiled_control_step


class PlanStart(NamedTuple):
    """What a control step reads of each ship, (B,) each; `geometry` the waypoints (B, N, 2) or the
    pieces (B, P, 5); `ui_prev` the last command where the step reads it; `wind` (V_w, beta_w) or None."""

    ship: tuple
    V_c: Tensor
    beta_c: Tensor
    geometry: Tensor
    wp_index: Tensor
    t: Tensor
    y_ss: Tensor
    ui_prev: Tensor | None
    wind: tuple[Tensor, Tensor] | None


def plan_start(env, td) -> PlanStart:
    """The start of a plan from a ship env's TensorDict (`ShipPathEnv` output or reset)."""
    p = env._control_step_params
    if p.drift is not None or p.gust is not None:
        raise ValueError(
            "planning needs a current and wind stationary over the plan: current=gauss_markov and wind=gusty "
            "draw noise no plan can know (use current=fixed|random|none, wind=none|constant)"
        )
    if p.waves is not None:
        raise ValueError(
            "planning does not take a sea yet: waves=jonswap moves the ship by phases the plan would have to "
            "carry (use waves=none)"
        )
    ship = env.state_type(*(td.get(k) for k in env.ship_keys))
    wind = tuple(td.get(("wind", k)) for k in ("V_w", "beta_w")) if env.blows else None
    return PlanStart(
        ship,
        td.get(("current", "V_c")),
        td.get(("current", "beta_c")),
        td.get(PIECES_KEY) if env.curved else td.get("waypoints"),
        td.get("wp_index"),
        td.get("t"),
        td.get("y_ss"),
        td.get("delta_c") if p.carries_command else None,
        wind,
    )


@dataclass(frozen=True)
class Surrogate:
    """The smooth objective a plan ascends, per control step.

    boundary: sigmoid((b - |y_e|) / (temperature b)); Gaussian: the reward itself; either times the
    heading gate smoothed as sigmoid((pi/2 - |psi_tilde|) / gate_width), plus the rudder-rate penalty
    (already smooth), plus `wide_weight` * exp(-y_e^2 / (2 (wide_lengths b)^2)), which has a gradient
    where the band's sigmoid is flat.
    """

    temperature: float = 0.1
    gate_width: float = 0.1  # rad
    wide_weight: float = 0.1
    wide_lengths: float = 10.0

    def __post_init__(self) -> None:
        for key in ("temperature", "gate_width", "wide_weight", "wide_lengths"):
            value = getattr(self, key)
            if not math.isfinite(value) or value < 0 or (value == 0 and key != "wide_weight"):
                raise ValueError(f"surrogate.{key} must be finite and > 0 (wide_weight >= 0), got {value!r}")


def surrogate_reward(
    p: StepParams, s: Surrogate, y_e: Tensor, psi_tilde: Tensor, penalty: Tensor, weights: Tensor | None = None
) -> Tensor:
    """The smooth stand-in for one step's reward (`Surrogate`), (B,): the env's reward, or with `weights`
    (B, 3) the terms of REWARD_TERMS weighted per ship."""
    gate = torch.sigmoid((0.5 * math.pi - psi_tilde.abs()) / s.gate_width)
    scale = s.temperature * p.b
    boundary = torch.sigmoid((p.b - torch.sqrt(y_e**2 + (0.1 * scale) ** 2)) / scale)
    gaussian = p.a * torch.exp(-(y_e**2) / (2.0 * p.sigma**2))
    wide = s.wide_weight * torch.exp(-(y_e**2) / (2.0 * (s.wide_lengths * p.b) ** 2))
    if weights is None:
        return (boundary if p.reward_kind == "boundary" else gaussian) * gate + penalty + wide
    return (weights[:, 0] * boundary + weights[:, 1] * gaussian) * gate + weights[:, 2] * penalty + wide


class Trajectory(NamedTuple):
    """A plan's outcome: the commands (B, H) rad; true rewards and the surrogate's per step (B, H), zero
    after a ship ends; the cross-track error (B, H); the state after the last step; whether a step was
    non-finite (B,)."""

    commands: Tensor
    reward: Tensor
    surrogate: Tensor
    y_e: Tensor
    end: PlanStart
    non_finite: Tensor


def model_params(p: StepParams, sub_step: float | None) -> StepParams:
    """The env's step constants with the integrator at `sub_step` s (None: the env's own)."""
    if sub_step is None or sub_step == p.sub_step:
        return p
    n = p.control_interval / sub_step
    if sub_step <= 0 or abs(n - round(n)) > 1e-9:
        raise ValueError(
            f"mpc.sub_step must divide the control interval ({p.control_interval} s) into a whole number of "
            f"steps, got {sub_step!r}"
        )
    return replace(p, sub_step=float(sub_step), substeps=round(n))


Feedback = Callable[[TensorDictBase], TensorDictBase]


def rollout(
    p: StepParams,
    start: PlanStart,
    z: Tensor,
    delta_max: float,
    surrogate: Surrogate | None = None,
    compiled: bool = True,
    feedback: Feedback | None = None,
    first: TensorDictBase | None = None,
    weights: Tensor | None = None,
    raw: bool = False,
) -> Trajectory:
    """H control steps of every ship under the parameters `z` (B, H), differentiable in `z`.

    Open loop (`feedback` None) the commands are delta_max * tanh(z). In closed loop they are the
    feedback's command plus delta_max * tanh(z), saturated at +-delta_max with the saturation's gradient
    passed straight through: at z = 0 the rollout is the feedback controller's own episode, and a
    correction of the commands early on is followed by the feedback, not carried open-loop to the end
    (what makes a whole episode's gradient usable). `feedback` is a TensorDict policy such as
    `LOSAutopilot`, called on the env's keys; `first` is the env's TensorDict at the start (its
    observation, and the feedback's own state unless `is_init` is set there; without `is_init` the
    feedback starts afresh). `weights` (B, 3) scores each ship on its own mix of the reward
    terms (REWARD_TERMS: boundary, Gaussian, rudder-rate penalty) instead of the env's reward. With `raw`
    `z` are the commands themselves (rad), open loop.

    Steps past the episode's end (t beyond `p.episode_length`) and after a ship leaves the corridor
    or turns non-finite earn nothing, as in the env. `compiled` runs the env's compiled control step
    (one graph per batch size, forward and backward); else the eager one.
    """
    step = compiled_control_step(p) if compiled else partial(control_step, p)
    s = surrogate or Surrogate()
    ship, wp_index, t, y_ss, ui_prev = start.ship, start.wp_index, start.t, start.y_ss, start.ui_prev
    alive = torch.ones_like(start.t)
    commands, rewards, smooth, y_es = [], [], [], []
    non_finite = torch.zeros_like(start.t, dtype=torch.bool)
    td = None
    if feedback is not None:
        if first is None:
            raise ValueError("a closed-loop rollout needs `first`, the env's TensorDict at the plan's start")
        td = first.select(*FEEDBACK_KEYS, strict=False).copy()
        td.set("is_init", first.get("is_init", torch.ones_like(start.t, dtype=torch.bool).unsqueeze(-1)))
    for k in range(z.shape[-1]):
        if raw:
            ui = z[..., k]
        elif td is None:
            ui = delta_max * torch.tanh(z[..., k])
        else:
            wanted = feedback(td).get("action").squeeze(-1) + delta_max * torch.tanh(z[..., k])
            ui = wanted + (wanted.clamp(-delta_max, delta_max) - wanted).detach()
        out = step(ship, ui, start.V_c, start.beta_c, start.geometry, wp_index, t, y_ss, ui_prev, None, start.wind)
        live = alive * (t < p.episode_length - 1e-6 * p.control_interval).to(alive.dtype)
        commands.append(ui)
        reward = out.reward if weights is None else (torch.stack(out.reward_terms, -1) * weights).sum(-1)
        rewards.append(reward * live)
        smooth.append(surrogate_reward(p, s, out.errors.y_e, out.psi_tilde, out.reward_terms[2], weights) * live)
        y_es.append(out.errors.y_e)
        non_finite = non_finite | (out.non_finite > 0)
        alive = alive * (1.0 - out.terminated)
        ship, wp_index, t, y_ss = out.ship, out.wp_index, out.t, out.y_ss
        ui_prev = ui if ui_prev is not None else None
        if td is not None:
            td = _feedback_input(td, out, start, p.curved)
    end = start._replace(ship=ship, wp_index=wp_index, t=t, y_ss=y_ss, ui_prev=ui_prev)
    return Trajectory(
        torch.stack(commands, -1),
        torch.stack(rewards, -1),
        torch.stack(smooth, -1),
        torch.stack(y_es, -1),
        end,
        non_finite,
    )


# what a feedback controller reads of the env's TensorDict (LOS, ILOS, PLOS), and its own state
FEEDBACK_KEYS = ("ship", "y_e", "gamma_p", "psi_tilde", "observation", "wp_index", "waypoints", PIECES_KEY, "los")


def _feedback_input(previous: TensorDictBase, out, start: PlanStart, curved: bool) -> TensorDictBase:
    """The env's keys after a step, as the feedback reads them, with the feedback's own state carried."""
    td = TensorDict(
        {
            "ship": out.ship._asdict(),
            "y_e": out.errors.y_e,
            "gamma_p": out.errors.gamma_p,
            "psi_tilde": out.psi_tilde,
            "observation": out.observation,
            "wp_index": out.wp_index,
            "is_init": torch.zeros_like(out.t, dtype=torch.bool).unsqueeze(-1),
        },
        batch_size=out.t.shape,
    )
    td.set(PIECES_KEY if curved else "waypoints", start.geometry)
    if "los" in previous:
        td.set("los", previous.get("los"))
    return td


def to_parameter(commands: Tensor, delta_max: float) -> Tensor:
    """z with delta_max * tanh(z) = commands (clipped just inside the limit)."""
    return torch.atanh((commands / delta_max).clamp(-0.999, 0.999))


def blocks_to_steps(z: Tensor, block: int, steps: int) -> Tensor:
    """(B, n_blocks) parameters held over `block` control steps each, cut to (B, steps)."""
    return z.repeat_interleave(block, dim=-1)[..., :steps]


class Optimised(NamedTuple):
    commands: Tensor  # (B, H) rad, the best sequence found per ship (open loop: replayed, it sails the same)
    value: Tensor  # (B,), its true return over the plan
    z: Tensor  # (B, n_blocks), the parameters of the best sequence (a warm start)
    start_value: Tensor  # (B,), the true return of the start (z0)
    history: list[float]  # the mean true return at each iteration (the start's first)


def optimise_commands(
    p: StepParams,
    start: PlanStart,
    z0: Tensor,
    delta_max: float,
    *,
    steps: int,
    iterations: int,
    lr: float,
    surrogate: Surrogate | None = None,
    block: int = 1,
    compiled: bool = True,
    feedback: Feedback | None = None,
    first: TensorDictBase | None = None,
    weights: Tensor | None = None,
    effort: float = 0.0,
    label: str = "the plan",
) -> Optimised:
    """Gradient ascent on the surrogate return over `steps` control steps from the parameters `z0`
    (B, n_blocks), each held over `block` steps (`rollout`: open loop, or corrections to `feedback`).
    Each iterate is scored by its true return (ties broken by the surrogate's) and the best command
    sequence per ship kept, the start's included; Adam moves z. `effort` > 0 charges the ascent
    effort * tanh(z)^2 per control step (a correction of the full rudder range held costs `effort` per
    step, against a reward of at most 1): a plan departs from its start only where that pays.

    A ship whose gradient is not finite takes no step at that iteration; a non-finite surrogate return
    stops with an error naming `label` and the iteration.
    """
    if steps <= 0:
        raise ValueError(f"{label}: the horizon must be at least one control step, got {steps}")
    z = z0.detach().clone().requires_grad_(True)
    optimiser = torch.optim.Adam([z], lr=lr)
    best = best_value = None
    history = []
    for i in range(iterations + 1):
        with torch.enable_grad():
            z_steps = blocks_to_steps(z, block, steps)
            traj = rollout(p, start, z_steps, delta_max, surrogate, compiled, feedback, first, weights)
            objective = traj.surrogate.sum(-1)
            if effort > 0:
                objective = objective - effort * (torch.tanh(z_steps) ** 2).sum(-1)
            loss = -objective.sum()
            if not bool(torch.isfinite(objective).all()):
                bad = (~torch.isfinite(objective)).nonzero().flatten().tolist()
                raise FloatingPointError(
                    f"{label}: the surrogate return is not finite at iteration {i} (ships {bad[:10]}); "
                    "lower the learning rate (lr)"
                )
        value = torch.where(traj.non_finite, -math.inf, traj.reward.sum(-1).detach())
        commands, smooth, now = traj.commands.detach(), objective.detach(), z.detach().clone()
        if best is None:
            best, best_z, best_value, best_smooth, start_value = commands.clone(), now, value, smooth, value
        else:  # the true return decides, the surrogate's breaks a tie (far from the band both are 0)
            better = (value > best_value) | ((value == best_value) & (smooth > best_smooth))
            best = torch.where(better.unsqueeze(-1), commands, best)
            best_z = torch.where(better.unsqueeze(-1), now, best_z)
            best_value = torch.where(better, value, best_value)
            best_smooth = torch.where(better, smooth, best_smooth)
        history.append(float(value.mean()))
        if i == iterations:
            break
        optimiser.zero_grad()
        loss.backward()
        # a ship whose gradient overflowed (a whole episode back through a high-gain feedback can pass
        # float32's range) takes no step this iteration: Adam would turn its inf into a NaN plan
        overflowed = ~torch.isfinite(z.grad).all(-1, keepdim=True)
        z.grad.masked_fill_(overflowed, 0.0)
        optimiser.step()
    return Optimised(best, best_value, best_z, start_value, history)
