"""Atomic checkpoints (write to a temporary file, then rename) and the standalone actor export."""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path

import torch
from torch import nn
from torchrl.modules import ProbabilisticActor

from vessel_env.task.env import (
    NEXT_CURVATURE_OBSERVATION,
    OBSERVATION_NAMES,
    OPTIONAL_OBSERVATIONS,
    PIECE_REMAINING_OBSERVATION,
    PREVIOUS_ACTION_OBSERVATION,
    RUDDER_OBSERVATION,
    YAW_RATE_OBSERVATION,
)
from vessel_env.training.builders import actor_backbone, observation_size
from vessel_env.training.config import saved_agent_schema
from vessel_env.training.overrides import tanh_module_map, tanh_normal_map


def save_atomic(state: dict, path: Path) -> Path:
    """torch.save `state` so that `path` is always either the old or the complete new file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    try:
        torch.save(state, tmp)
    except (OSError, RuntimeError) as err:  # a full disk surfaces as "unexpected pos ..." from the zip writer
        tmp.unlink(missing_ok=True)
        raise OSError(
            f"could not write the checkpoint {path} ({type(err).__name__}: {str(err).strip()[:200]}); is the disk "
            "full? The previous checkpoint is kept"
        ) from err
    os.replace(tmp, path)
    return path


def load_checkpoint(run_dir: str | Path, key: str = "train.resume") -> dict:
    """The run's last checkpoint, loaded with `weights_only=True`: tensors and plain Python types only.

    A checkpoint holds state dicts, counters, metric rows, RNG states and the config with its
    enums as strings, so nothing in it needs unpickling code; a file that does (crafted, or not a
    checkpoint) or is truncated fails with one line naming it.
    """
    path = Path(run_dir) / "checkpoints" / "last.pt"
    if not path.is_file():
        raise FileNotFoundError(f"{key}={run_dir!s}: no checkpoint at {path}")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises UnpicklingError, RuntimeError, EOFError... by the kind of damage
        cause = (str(err).strip().splitlines() or [type(err).__name__])[-1][:300]
        raise ValueError(
            f"{key}={run_dir!s}: {path} is not a loadable checkpoint ({type(err).__name__}: {cause}); "
            "checkpoints load with weights_only=True (tensors and plain Python types only)"
        ) from None


# the networks' weights a transfer copies; the actor's output bounds stay the new vessel's
_BOUND_SUFFIXES = (".action_low", ".action_high")


def init_from_run(loss: nn.Module, run_dir: str | Path, agent: str | None = None) -> dict:
    """Load another run's actor, critic and target networks into `loss` for `train.init_from`.

    The source must have trained the same agent (`agent`, agent_name's ddpg/td3/sac/crossq, when
    given), and every weight must fit: a different observation layout (env.observe_rudder etc.) or network
    size gives one error naming the mismatching entries. Returns the source run's saved config.
    """
    source = load_checkpoint(run_dir, key="train.init_from")
    trained, _ = saved_agent_schema(source["config"].get("agent", {}))
    if agent is not None and trained != agent:
        raise ValueError(f"train.init_from={run_dir!s}: that run trained agent={trained}, this one is agent={agent}")
    weights = {k: v for k, v in source["loss"].items() if not k.endswith(_BOUND_SUFFIXES)}
    own = loss.state_dict()
    bad = [
        f"{k}: {tuple(v.shape)} there, {tuple(own[k].shape)} here"
        for k, v in weights.items()
        if k in own and tuple(v.shape) != tuple(own[k].shape)
    ]
    missing = sorted(set(own) - set(weights) - {k for k in own if k.endswith(_BOUND_SUFFIXES)})
    if bad or missing:
        env = source["config"].get("env", {})
        was = ", ".join(f"env.{flag}={env.get(flag, False)}" for flag, _ in OPTIONAL_OBSERVATIONS)
        raise ValueError(
            f"train.init_from={run_dir!s}: its networks do not fit this run's (observation layout or network "
            f"sizes differ; it was trained with {was}): " + "; ".join(bad[:4] + [f"missing {k}" for k in missing[:4]])
        )
    own.update(weights)
    loss.load_state_dict(own)
    return source["config"]


INPUT_UNITS = ("m", "m/s", "rad, wrapped to (-pi, pi]", "rad/s", "m/s (surge perturbation about U0)", "m/s")


class BoundedPolicy(nn.Module):
    """The actor as a plain module: raw observation (..., 6 or 7) -> rudder command (..., 1) in rad,
    through the training actor's own bound map, so that both give the same bits: TorchRL's TanhModule
    for a deterministic actor (DDPG, TD3), its TanhNormal's deterministic sample (the bound map of tanh
    of the Gaussian's mean) for a stochastic one (SAC, CrossQ)."""

    def __init__(self, backbone: nn.Module, low: torch.Tensor, high: torch.Tensor, stochastic: bool) -> None:
        super().__init__()
        self.backbone = backbone
        self.bound_map = tanh_normal_map if stochastic else tanh_module_map
        self.register_buffer("low", low.detach().clone().reshape(-1)[:1])
        self.register_buffer("high", high.detach().clone().reshape(-1)[:1])

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return self.bound_map(self.backbone(observation), self.low, self.high)


ACTOR_FILE = "actor.pt2"  # a torch.export program (older versions exported a TorchScript actor.pt, still read)


EXTRA_UNITS = {
    RUDDER_OBSERVATION: "rad, actual rudder angle, positive as the command (env.observe_rudder)",
    PREVIOUS_ACTION_OBSERVATION: "rad, the previous rudder command (env.observe_previous_action)",
    YAW_RATE_OBSERVATION: "rad/s, the ship's yaw rate r (env.observe_yaw_rate)",
    PIECE_REMAINING_OBSERVATION: "m, along the path to the active piece's end (env.observe_path_preview)",
    NEXT_CURVATURE_OBSERVATION: "1/m, the next piece's curvature, > 0 to starboard (env.observe_path_preview)",
}


def export_actor(
    actor, action_spec, out_dir: Path, extra: dict | None = None, fields: tuple[str, ...] | None = None
) -> Path:
    """Export the actor with torch.export (`actor.pt2`, any batch size) and its conventions (`actor.json`).

    `fields` names the observation entries (`task.env.observation_names`; default eq. 10's six, and
    the rudder as a 7th). Loads with `torch.export.load("actor.pt2").module()`, no Hydra or project
    code needed.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    backbone = actor_backbone(actor)
    n_obs = observation_size(backbone)
    if fields is None:
        fields = OBSERVATION_NAMES + ((RUDDER_OBSERVATION,) if n_obs == len(OBSERVATION_NAMES) + 1 else ())
    if len(fields) != n_obs:
        raise ValueError(f"the actor reads {n_obs} observation entries, but {len(fields)} are named: {fields}")
    names = list(fields)
    units = list(INPUT_UNITS) + [EXTRA_UNITS[name] for name in names[len(INPUT_UNITS) :]]
    low, high = action_spec.space.low, action_spec.space.high
    policy = BoundedPolicy(backbone, low, high, stochastic=isinstance(actor, ProbabilisticActor)).to("cpu").eval()
    program = torch.export.export(policy, (torch.zeros(2, n_obs),), dynamic_shapes=({0: torch.export.Dim("batch")},))
    for node in program.graph.nodes:  # the source lines that traced it: paths of this machine, not the actor's
        node.meta.pop("stack_trace", None)
    torch.export.save(program, out_dir / ACTOR_FILE)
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
    return out_dir / ACTOR_FILE


def actor_file(actor_dir: Path) -> Path | None:
    """The exported actor in `actor_dir`: actor.pt2, or an older run's TorchScript actor.pt; None if neither."""
    for name in (ACTOR_FILE, "actor.pt"):
        if (actor_dir / name).is_file():
            return actor_dir / name
    return None


def load_actor(actor_dir: Path) -> nn.Module:
    """An exported actor as a module on the CPU: observation (..., n) -> rudder command (..., 1), rad."""
    path = actor_file(Path(actor_dir))
    if path is None:
        raise FileNotFoundError(f"{actor_dir}: no {ACTOR_FILE} (or actor.pt)")
    try:
        if path.suffix == ".pt2":
            return torch.export.load(path).module()
        with warnings.catch_warnings():  # TorchScript, deprecated in torch 2.13: older runs only
            warnings.simplefilter("ignore", DeprecationWarning)
            return torch.jit.load(str(path), map_location="cpu")
    except Exception as err:  # zip, pickle or format errors, by the kind of damage
        cause = (str(err).strip().splitlines() or [type(err).__name__])[-1][:200]
        raise ValueError(f"{path} is not a loadable exported actor ({type(err).__name__}: {cause})") from None
