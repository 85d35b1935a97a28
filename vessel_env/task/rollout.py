"""One rollout for every controller, and the path-following metrics computed from it.

Any TensorDict policy that writes "action" from the env's output (trained actor, actor + SSE,
LOS, ILOS) runs through `run_episode`, so comparisons are like for like.

On the project's own env (a `ShipPathEnv`, bare or behind its `InitTracker`) `run_episode` steps
the env itself (`direct_rollout`) and returns what TorchRL's `env.rollout(auto_reset=False,
break_when_any_done=False)` returns, key for key and bit for bit (tests/test_rollout.py): the
policy on the whole step output, the env's `_step` (the action check and the compiled control
step), TorchRL's `step_mdp` rule (next's entries but the reward, and the root's other entries but
the action, carried on: a policy's integrator state such as LOS's ("los", "y_int")), the partial
reset of a done ship through TorchRL's `maybe_reset`, and the (ships, steps) stack once, leaf by
leaf. At 16 ships an episode takes about two thirds of the time of TorchRL's rollout, which adds
per-step spec, transform and stacking work (docs/performance.md, "Evaluation"). Any other env goes
through `env.rollout`.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.envs import EnvBase, InitTracker, TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type

from vessel_env.task.env import ShipPathEnv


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
        if steps_directly(env):
            return direct_rollout(env, policy, td, steps)
        return env.rollout(steps, policy, tensordict=td, auto_reset=False, break_when_any_done=False)


def steps_directly(env: EnvBase) -> bool:
    """Whether `direct_rollout` reproduces `env.rollout` for `env`: the project's ship env, bare or
    behind the one InitTracker (on "is_init") the project puts around it."""
    if isinstance(env, TransformedEnv):
        transforms = list(env.transform) if hasattr(env.transform, "__iter__") else [env.transform]
        tracker_only = len(transforms) == 1 and isinstance(transforms[0], InitTracker)
        return tracker_only and transforms[0].init_key == "is_init" and type(env.base_env) is ShipPathEnv
    return type(env) is ShipPathEnv


def direct_rollout(env: EnvBase, policy, td: TensorDictBase, steps: int) -> TensorDict:
    """`env.rollout(steps, policy, tensordict=td, auto_reset=False, break_when_any_done=False)` for a
    ship env (`steps_directly`), stepped without TorchRL's per-step bookkeeping (module docstring)."""
    base = env.base_env if isinstance(env, TransformedEnv) else env
    tracked = base is not env
    not_init = torch.zeros((*base.batch_size, 1), dtype=torch.bool, device=base.device)
    roots, nexts, carried = [], [], None
    cur = td
    for i in range(steps):
        out = policy(cur)
        if out is not cur:  # a policy that returns a new TensorDict (TorchRL: update in place)
            cur.update(out)
        nxt = base._step(cur)
        if tracked:
            nxt.set("is_init", not_init)  # InitTracker on a step
        roots.append(cur)
        nexts.append(nxt)
        if i == steps - 1:
            break
        if carried is None:  # the root's entries that a step does not write, but the action
            written = set(nxt.keys(True, True)) | {"action"}
            carried = [k for k in cur.keys(True, True) if k not in written]
        following = nxt.exclude("reward")
        for key in carried:
            following.set(key, cur.get(key))
        if bool(nxt.get("done").any()):  # a new structure first: the reset must not write into `nxt`
            following = env.maybe_reset(following.clone(recurse=False))
        cur = following
    return _stacked(roots, dim=1).set("next", _stacked(nexts, dim=1))


def _stacked(tds: list[TensorDictBase], dim: int) -> TensorDict:
    """The TensorDicts' leaves stacked along `dim` (one torch.stack per leaf, not one per nested
    TensorDict as `torch.stack` of TensorDicts does)."""
    first = tds[0]
    batch = (*first.batch_size[:dim], len(tds), *first.batch_size[dim:])
    out = TensorDict(batch_size=batch, device=first.device)
    for key in first.keys(True, True):
        out.set(key, torch.stack([td.get(key) for td in tds], dim))
    return out


def alive_mask(rollout: TensorDictBase) -> torch.Tensor:
    """(B, T) True for the steps before and at a ship's first `done` (later steps are void)."""
    done = rollout["next", "done"][..., 0]
    return (done.cumsum(-1) - done.long()) == 0


def episode_metrics(rollout: TensorDictBase, settle_time: float = 200.0) -> dict[str, float]:
    """Return, cross-track and rudder metrics averaged over ships (`ship_metrics_of`, per ship)."""
    return {k: float(v.mean()) for k, v in ship_metrics_of(rollout, settle_time).items()}


def ship_metrics_of(rollout: TensorDictBase, settle_time: float = 200.0) -> dict[str, torch.Tensor]:
    """Return, cross-track and rudder metrics of each ship, (B,) each.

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
    return metrics
