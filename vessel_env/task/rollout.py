"""One rollout for every controller, and the path-following metrics computed from it.

Any TensorDict policy that writes "action" from the env's output (trained actor, actor + SSE,
LOS, ILOS) runs through `run_episode`, so comparisons are like for like.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type


def run_episode(
    env: EnvBase, policy, scenario: TensorDictBase | None = None, seed: int | None = None
) -> TensorDictBase:
    """A full episode of every ship, deterministic policy, shape (B, T).

    Ships start from `scenario` (explicit initial conditions) or, with `seed`, from the env's
    random starts drawn with that seed, so repeated calls see identical scenarios.
    """
    base = env.base_env if hasattr(env, "base_env") else env
    if seed is not None:
        base.set_seed(seed)
    steps = base.env_cfg.steps_per_episode
    td = env.reset(scenario.clone(), set_state=True) if scenario is not None else env.reset()
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        return env.rollout(steps, policy, tensordict=td, auto_reset=False, break_when_any_done=False)


def alive_mask(rollout: TensorDictBase) -> torch.Tensor:
    """(B, T) True for the steps before and at a ship's first `done` (later steps are void)."""
    done = rollout["next", "done"][..., 0]
    return (done.cumsum(-1) - done.long()) == 0


def episode_metrics(rollout: TensorDictBase, settle_time: float = 200.0) -> dict[str, float]:
    """Return, cross-track and rudder metrics averaged over ships.

    return                  sum of per-step rewards (the reward the env was configured with)
    return_<term>           the same for each reward term (boundary, gaussian, rudder_rate)
    rms_y_e                 m, over the whole episode
    final_abs_y_e           m, at the last step
    steady_abs_y_e          m, mean |y_e| over each ship's last `settle_time` seconds
    rudder_total_variation  deg, sum |delta_k+1 - delta_k| of the actual rudder
    mean_abs_delta_dot      deg/s, mean |actual rudder rate|
    """
    alive = alive_mask(rollout).to(rollout["next", "reward"].dtype)
    nxt = rollout["next"]
    n_alive = alive.sum(-1).clamp_min(1)
    y_e = nxt["y_e"]
    dt = float(nxt["t"][0, 0] - rollout["t"][0, 0])
    last = (n_alive.long() - 1).unsqueeze(-1)
    settle = (nxt["t"] > nxt["t"].gather(-1, last) - settle_time).to(alive.dtype) * alive
    delta_deg = torch.rad2deg(torch.cat([rollout["ship", "delta"][:, :1], nxt["ship", "delta"]], -1))
    d_delta = (delta_deg[:, 1:] - delta_deg[:, :-1]).abs() * alive
    metrics = {
        "return": (nxt["reward"][..., 0] * alive).sum(-1),
        "rms_y_e": ((y_e**2 * alive).sum(-1) / n_alive).sqrt(),
        "final_abs_y_e": y_e.gather(-1, last).squeeze(-1).abs(),
        "steady_abs_y_e": (y_e.abs() * settle).sum(-1) / settle.sum(-1).clamp_min(1),
        "rudder_total_variation": d_delta.sum(-1),
        "mean_abs_delta_dot": d_delta.sum(-1) / n_alive / dt,
        "terminated_fraction": nxt["terminated"][..., 0].any(-1).to(alive.dtype),
    }
    for name, value in nxt["reward_terms"].items():
        metrics[f"return_{name}"] = (value * alive).sum(-1)
    return {k: float(v.mean()) for k, v in metrics.items()}
