"""Atomic checkpoints (write to a temporary file, then rename) and the standalone actor export."""

from __future__ import annotations

import json
import os
from pathlib import Path

import torch
from torch import nn

from vessel_env.env import OBSERVATION_NAMES, RUDDER_OBSERVATION
from vessel_env.training.builders import actor_backbone


def save_atomic(state: dict, path: Path) -> Path:
    """torch.save `state` so that `path` is always either the old or the complete new file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    torch.save(state, tmp)
    os.replace(tmp, path)
    return path


def load_checkpoint(run_dir: str | Path) -> dict:
    """The run's last checkpoint, loaded with `weights_only=True`: tensors and plain Python types only.

    A checkpoint holds state dicts, counters, metric rows, RNG states and the config with its
    enums as strings, so nothing in it needs unpickling code; a file that does (crafted, or not a
    checkpoint) or is truncated fails with one line naming it.
    """
    path = Path(run_dir) / "checkpoints" / "last.pt"
    if not path.is_file():
        raise FileNotFoundError(f"train.resume={run_dir!s}: no checkpoint at {path}")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises UnpicklingError, RuntimeError, EOFError... by the kind of damage
        cause = (str(err).strip().splitlines() or [type(err).__name__])[-1][:300]
        raise ValueError(
            f"train.resume={run_dir!s}: {path} is not a loadable checkpoint ({type(err).__name__}: {cause}); "
            "checkpoints load with weights_only=True (tensors and plain Python types only)"
        ) from None


INPUT_UNITS = ("m", "m/s", "rad, wrapped to (-pi, pi]", "rad/s", "m/s (surge perturbation about U0)", "m/s")


class BoundedPolicy(nn.Module):
    """The actor as a plain module: raw observation (..., 6 or 7) -> rudder command (..., 1) in rad."""

    def __init__(self, backbone: nn.Module, low: torch.Tensor, high: torch.Tensor) -> None:
        super().__init__()
        self.backbone = backbone
        self.register_buffer("low", low.detach().clone().reshape(-1)[:1])
        self.register_buffer("high", high.detach().clone().reshape(-1)[:1])

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        # the same map as torchrl's TanhModule: tanh onto [low, high]
        mid, half = (self.high + self.low) / 2, (self.high - self.low) / 2
        return mid + half * torch.tanh(self.backbone(observation))


def export_actor(actor, action_spec, out_dir: Path, extra: dict | None = None) -> Path:
    """Export the actor as TorchScript (`actor.pt`) with a JSON of its conventions (`actor.json`).

    Loads with `torch.jit.load("actor.pt")`, no Hydra or project code needed.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    backbone = actor_backbone(actor)
    n_obs = backbone[0].scale.numel()  # the ObservationScale in front of the MLP: 6, or 7 with the rudder
    names, units = list(OBSERVATION_NAMES), list(INPUT_UNITS)
    if n_obs == len(names) + 1:
        names.append(RUDDER_OBSERVATION)
        units.append("rad, actual rudder angle, positive as the command (env.observe_rudder)")
    policy = BoundedPolicy(backbone, action_spec.space.low, action_spec.space.high).to("cpu").eval()
    # traced (torchrl's MLP takes *inputs, which scripting rejects); the graph has no branches
    scripted = torch.jit.trace(policy, torch.zeros(1, n_obs))
    scripted.save(str(out_dir / "actor.pt"))
    conventions = {
        "input": {"name": "observation", "shape": [-1, n_obs], "dtype": "float32", "fields": names},
        "input_units": units,
        "output": {"name": "delta_c", "shape": [-1, 1], "unit": "rad"},
        "output_convention": "commanded rudder angle ui of MSS mariner.m: positive turns the ship to starboard",
        "output_bounds_rad": [float(policy.low), float(policy.high)],
        "observation": "Martinsen & Lekkas (2018) eq. 10: [y_e, y_e_dot, psi_tilde, psi_tilde_dot, u, v]",
        **(extra or {}),
    }
    (out_dir / "actor.json").write_text(json.dumps(conventions, indent=2))
    return out_dir / "actor.pt"
