"""Per-ship path-following metrics of a scenario rollout, and their summary over seeds.

Settled windows: the rudder and steady-error metrics leave out the first `settle_time` (150 s) after
the start and after each waypoint switch, where every controller is still converging. Every metric is
kept per ship (one ship per seed) and summarised as mean and 95 % bootstrap interval
(`vessel_env.study.stats`).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import torch
from tensordict import TensorDictBase

from vessel_env.study.scenarios import VARIANTS
from vessel_env.study.stats import mean_ci
from vessel_env.task.rollout import alive_mask

SETTLE_TIME = 150.0  # s left out after the start and after each waypoint switch
MIN_SETTLED = 50.0  # s, a leg counts in the steady error when at least this much of it is settled


def settled_mask(rollout: TensorDictBase, settle_time: float = SETTLE_TIME) -> torch.Tensor:
    """(B, T) True where a ship is alive and more than `settle_time` s past the start and its last switch."""
    nxt = rollout["next"]
    t, wp = nxt["t"].double(), nxt["wp_index"]
    h = float(nxt["t"][0, 0] - rollout["t"][0, 0])
    switched = torch.ones_like(wp, dtype=torch.bool)
    switched[:, 1:] = wp[:, 1:] != wp[:, :-1]
    # time each leg began: the start (t - h = 0 at the first step) or the switch
    leg_start = torch.where(switched, t - h, torch.full_like(t, -math.inf)).cummax(-1).values
    return alive_mask(rollout) & (t - leg_start > settle_time)


def ship_metrics(rollout: TensorDictBase, settle_time: float = SETTLE_TIME) -> dict[str, list]:
    """Per-ship metrics of a (B, T) rollout: lists of B values (leg lists for `steady_abs_y_e_legs`).

    reward[<variant>]              cumulative reward under each of Table 1's variants (the env's c)
    return_<term>                  cumulative boundary / gaussian / rudder-rate term
    rms_y_e                        m, whole episode
    steady_abs_y_e                 m, mean over legs of each leg's mean |y_e| on its settled window
                                   (legs with >= MIN_SETTLED s settled)
    steady_abs_y_e_legs            m, the same per leg (NaN: too short to settle)
    rudder_tv                      deg, total variation of the actual rudder, whole episode (paper)
    rudder_tv_settled              deg, the same on the settled windows
    rudder_tv_commanded_settled    deg, total variation of the command on the settled windows
    rms_delta_dot_settled          deg/s, RMS actual rudder rate on the settled windows
    settled_s                      s, length of the settled windows
    """
    data = rollout.detach().to("cpu")
    nxt = data["next"]
    alive = alive_mask(data)
    settled = settled_mask(data, settle_time)
    h = float(nxt["t"][0, 0] - data["t"][0, 0])
    y_e = nxt["y_e"].double()
    delta = torch.rad2deg(torch.cat([data["ship", "delta"][:, :1], nxt["ship", "delta"]], -1).double())
    d_delta = (delta[:, 1:] - delta[:, :-1]).abs()
    command = torch.rad2deg(data["action"][..., 0].double())
    d_command = torch.zeros_like(command)
    d_command[:, 1:] = (command[:, 1:] - command[:, :-1]).abs()
    s, a = settled.double(), alive.double()
    n_settled = s.sum(-1)
    out: dict[str, list] = {}
    terms = {name: (value.double() * a).sum(-1) for name, value in nxt["reward_terms"].items()}
    for variant, (term, penalised) in VARIANTS.items():
        out[f"reward[{variant}]"] = (terms[term] + (terms["rudder_rate"] if penalised else 0.0)).tolist()
    out |= {f"return_{name}": value.tolist() for name, value in terms.items()}
    out["rms_y_e"] = ((y_e**2 * a).sum(-1) / a.sum(-1).clamp_min(1)).sqrt().tolist()
    legs = []
    wp = nxt["wp_index"]
    for i in range(y_e.shape[0]):
        row = []
        for k in range(data["waypoints"].shape[-2] - 1):
            on = settled[i] & (wp[i] == k)
            row.append(float(y_e[i][on].abs().mean()) if float(on.sum()) * h >= MIN_SETTLED else math.nan)
        legs.append(row)
    out["steady_abs_y_e_legs"] = legs
    out["steady_abs_y_e"] = [_nanmean(row) for row in legs]
    out["rudder_tv"] = (d_delta * a).sum(-1).tolist()
    out["rudder_tv_settled"] = (d_delta * s).sum(-1).tolist()
    out["rudder_tv_commanded_settled"] = (d_command * s).sum(-1).tolist()
    rate = d_delta / h
    out["rms_delta_dot_settled"] = ((rate**2 * s).sum(-1) / n_settled.clamp_min(1)).sqrt().tolist()
    out["settled_s"] = (n_settled * h).tolist()
    return out


def _nanmean(values: list[float]) -> float:
    finite = [v for v in values if math.isfinite(v)]
    return sum(finite) / len(finite) if finite else math.nan


def summarise(per_ship: dict[str, list]) -> dict[str, dict]:
    """Every scalar metric as mean and bootstrap interval over the ships (the seeds)."""
    out = {}
    for key, values in per_ship.items():
        if key == "steady_abs_y_e_legs":
            legs = list(zip(*values, strict=True))
            out[key] = [mean_ci(leg) for leg in legs]
        else:
            out[key] = mean_ci(values)
    return out


def controller_metrics(rollout: TensorDictBase) -> dict[str, float]:
    """The per-ship metrics averaged over ships (one number per metric)."""
    return {k: v["mean"] for k, v in summarise(ship_metrics(rollout)).items() if isinstance(v, dict)}


def write_json(path: Path, payload: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(payload, indent=2, default=float))
