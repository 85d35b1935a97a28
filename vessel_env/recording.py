"""Rerun recordings (`.rrd`) of episodes: map with path, track, hull and current; time series.

Written with `RecordingStream.save` (never a viewer). Open one with `rerun path/to/file.rrd`.
Map coordinates: East to the right, North up (the 2D view draws (east, -north)), metres.
Timeline "sim_time" is simulation time in seconds.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from tensordict import TensorDictBase

from vessel_env.mariner import L_PP

BEAM = 23.17  # m, Mariner beam (Chislett & Strom-Tejsen 1965); used only to draw the hull
# hull outline in BODY axes (x forward, y starboard), m: a pointed bow over the last 15 % of L
_HULL = np.array(
    [
        [L_PP / 2, 0.0],
        [0.35 * L_PP, BEAM / 2],
        [-L_PP / 2, BEAM / 2],
        [-L_PP / 2, -BEAM / 2],
        [0.35 * L_PP, -BEAM / 2],
        [L_PP / 2, 0.0],
    ]
)
PLOTS = ("y_e", "psi_tilde", "delta", "delta_c")


def _to_view(north: np.ndarray, east: np.ndarray) -> np.ndarray:
    return np.stack([east, -north], axis=-1)


def hull_outline(x: float, y: float, psi: float) -> np.ndarray:
    """The hull polygon at NED position (x, y) m and heading psi rad, in view coordinates."""
    c, s = math.cos(psi), math.sin(psi)
    north = x + c * _HULL[:, 0] - s * _HULL[:, 1]
    east = y + s * _HULL[:, 0] + c * _HULL[:, 1]
    return _to_view(north, east)


def blueprint() -> rrb.Blueprint:
    plots = [rrb.TimeSeriesView(origin=f"plots/{name}", name=name) for name in PLOTS]
    plots.append(rrb.TimeSeriesView(origin="plots/reward", name="reward terms"))
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial2DView(origin="map", name="map (East right, North up)"),
            rrb.Vertical(*plots),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


def record_episode(
    rollout: TensorDictBase, path: str | Path, *, title: str, ships: int = 4, hull_every: int = 10
) -> Path:
    """Write the first `ships` ships of a (B, T) rollout to a `.rrd` file and return its path."""
    return record_rollouts({"": rollout}, path, title=title, ships=ships, hull_every=hull_every)


def record_rollouts(
    rollouts: dict[str, TensorDictBase], path: str | Path, *, title: str, ships: int = 4, hull_every: int = 10
) -> Path:
    """Several rollouts (e.g. one per controller on one scenario) in one `.rrd`, each under its label."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream("vessel_env", recording_id=title)
    rec.save(path, default_blueprint=blueprint())
    for label, rollout in rollouts.items():
        _log_rollout(rec, rollout, label, ships, hull_every)
    rec.flush()
    rec.disconnect()
    return path


def _entity_label(label: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in label).strip("_")


def _log_rollout(rec: rr.RecordingStream, rollout: TensorDictBase, label: str, ships: int, hull_every: int) -> None:
    data = rollout.detach().to("cpu")
    nxt = data["next"]
    t = nxt["t"].double().numpy()
    series = {
        "y_e": nxt["y_e"].double().numpy(),
        "psi_tilde": np.degrees(nxt["psi_tilde"].double().numpy()),
        # the actual rudder in the command's sign (positive turns to starboard), deg
        "delta": -np.degrees(nxt["ship", "delta"].double().numpy()),
        "delta_c": np.degrees(data["action"][..., 0].double().numpy()),
    }
    rewards = {name: value.double().numpy() for name, value in nxt["reward_terms"].items()}
    for i in range(min(ships, data.shape[0])):
        ship = f"{_entity_label(label)}/ship_{i}" if label else f"ship_{i}"
        wps = data["waypoints"][i, 0].double().numpy()
        rec.log(
            f"map/path/{ship}", rr.LineStrips2D([_to_view(wps[:, 0], wps[:, 1])], colors=[128, 128, 128]), static=True
        )
        rec.log(f"map/waypoints/{ship}", rr.Points2D(_to_view(wps[:, 0], wps[:, 1]), radii=15.0), static=True)
        north = np.concatenate([data["ship", "x"][i, :1].double().numpy(), nxt["ship", "x"][i].double().numpy()])
        east = np.concatenate([data["ship", "y"][i, :1].double().numpy(), nxt["ship", "y"][i].double().numpy()])
        rec.log(f"map/track/{ship}", rr.LineStrips2D([_to_view(north, east)]), static=True)
        V_c, beta_c = float(data["current", "V_c"][i, 0]), float(data["current", "beta_c"][i, 0])
        arrow = 200.0 * V_c * np.array([math.sin(beta_c), -math.cos(beta_c)])  # 200 m per m/s
        rec.log(
            f"map/current/{ship}",
            rr.Arrows2D(origins=[_to_view(north[:1], east[:1])[0]], vectors=[arrow], labels=[f"{V_c:.2f} m/s"]),
            static=True,
        )
        psi = nxt["ship", "psi"][i].double().numpy()
        for k in range(0, len(t[i]), hull_every):
            rec.set_time("sim_time", duration=float(t[i, k]))
            rec.log(f"map/hull/{ship}", rr.LineStrips2D([hull_outline(north[k + 1], east[k + 1], psi[k])]))
        times = rr.TimeColumn("sim_time", duration=t[i])
        for name, values in series.items():
            rec.send_columns(f"plots/{name}/{ship}", indexes=[times], columns=rr.Scalars.columns(scalars=values[i]))
        for name, values in rewards.items():
            rec.send_columns(
                f"plots/reward/{name}/{ship}", indexes=[times], columns=rr.Scalars.columns(scalars=values[i])
            )
