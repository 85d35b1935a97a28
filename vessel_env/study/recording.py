"""Rerun recordings (`.rrd`) of episodes: map with path, track, hull and current; time series.

Written with `RecordingStream.save` (never a viewer). Open one with `rerun path/to/file.rrd`.
Map coordinates: East to the right, North up (the 2D view draws (east, -north)), metres.
Timeline "sim_time" is simulation time in seconds.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from tensordict import TensorDictBase

from vessel_env.ships.hull import hull_outline, to_view
from vessel_env.ships.vessels import VESSELS
from vessel_env.task.rollout import alive_mask
from vessel_env.training.config import Config

PLOTS = {  # entity name -> view title, with its unit
    "y_e": "cross-track error y_e (m)",
    "psi_tilde": "heading error ψ̃ (deg)",
    "delta": "actual rudder δ (deg, + turns to starboard)",
    "delta_c": "commanded rudder δ_c (deg)",
}
REWARD_VIEWS = {  # reward term -> view title
    "boundary": "reward: boundary term (per step)",
    "gaussian": "reward: Gaussian term (per step)",
    "rudder_rate": "reward: rudder-rate penalty (per step)",
}
# one colour per drawn ship (track, hull and every plot alike): tab10
PALETTE = [
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
    (188, 189, 34),
    (23, 190, 207),
]
WHOLE_EPISODE = rrb.VisibleTimeRange(
    "sim_time", start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.infinite()
)
LABELLED_SHIPS = 8  # ships of a recording named on the map; more names overlap
SCALE_BARS_KM = (0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0)  # the map's scale bar: the one nearest 1/5 of its extent


def path_polyline(waypoints: np.ndarray, pieces: np.ndarray | None, spacing: float = 50.0) -> np.ndarray:
    """(n, 2) NED points along a path: the waypoints of straight legs, or points every `spacing` m
    along each line and arc of a curved path (`vessel_env.task.path` pieces)."""
    if pieces is None:
        return waypoints
    points = []
    for x0, y0, gamma0, kappa, length in pieces:  # PIECE_FIELDS
        s = np.linspace(0.0, max(length, 0.0), max(2, int(length // spacing) + 2))
        if kappa == 0:
            points.append(np.stack([x0 + s * math.cos(gamma0), y0 + s * math.sin(gamma0)], -1))
        else:
            sign, radius = math.copysign(1.0, kappa), 1.0 / abs(kappa)
            cx, cy = x0 - sign * radius * math.sin(gamma0), y0 + sign * radius * math.cos(gamma0)
            theta = gamma0 + kappa * s
            points.append(np.stack([cx + sign * radius * np.sin(theta), cy - sign * radius * np.cos(theta)], -1))
    return np.concatenate(points)


def blueprint(duration: float = 1000.0, bounds: np.ndarray | None = None) -> rrb.Blueprint:
    """The map beside one plot per signal and per reward term, each opening on the whole episode
    (0 to `duration` s). The map opens on `bounds` ((2, 2) view coordinates, min and max: where the
    ships sail, not the far ends of the paths). Only the first plot has a legend: the colours are the
    ships' on the map, and legends in the other, short plots hid their curves."""
    whole = rrb.archetypes.TimeAxis(
        view_range=rr.encodings.TimeRange(
            start=rr.encodings.TimeRangeBoundary.absolute(seconds=0.0),
            end=rr.encodings.TimeRangeBoundary.absolute(seconds=float(duration)),
        ),
        zoom_lock=False,
    )
    origins = {f"plots/{name}": title for name, title in PLOTS.items()}
    origins |= {f"plots/reward/{term}": title for term, title in REWARD_VIEWS.items()}
    plots = [
        rrb.TimeSeriesView(
            origin=origin,
            name=title,
            time_ranges=WHOLE_EPISODE,
            axis_x=whole,
            plot_legend=rrb.PlotLegend(corner=rrb.components.Corner2D.RightTop, visible=k == 0),
        )
        for k, (origin, title) in enumerate(origins.items())
    ]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial2DView(
                origin="map",
                name="map, m (East right, North up; scale bar bottom left)",
                visual_bounds=None
                if bounds is None
                else rrb.VisualBounds2D(x_range=bounds[:, 0].tolist(), y_range=bounds[:, 1].tolist()),
            ),
            rrb.Vertical(*plots),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


def record_episode(
    rollout: TensorDictBase,
    path: str | Path,
    *,
    title: str,
    ships: int = 4,
    hull_every: int = 10,
    vessel: str = "mariner",
) -> Path:
    """Write the first `ships` ships of a (B, T) rollout to a `.rrd` file and return its path."""
    return record_rollouts({"": rollout}, path, title=title, ships=ships, hull_every=hull_every, vessel=vessel)


def evaluation_recorder(cfg: Config) -> Callable[[TensorDictBase, int, Path], None] | None:
    """`train()`'s `on_evaluate` hook for `logger.rerun`: each evaluation's first `logger.rerun_ships`
    ships as <run>/recordings/eval_<iteration>.rrd; None when recordings are off."""
    if not cfg.logger.rerun:
        return None

    def record(rollout: TensorDictBase, iteration: int, run_dir: Path) -> None:
        record_episode(
            rollout,
            Path(run_dir) / "recordings" / f"eval_{iteration:05d}.rrd",
            title=f"eval_{iteration:05d}",
            ships=cfg.logger.rerun_ships,
            hull_every=cfg.logger.hull_every,
            vessel=cfg.vessel.name.value,
        )

    return record


def record_rollouts(
    rollouts: dict[str, TensorDictBase],
    path: str | Path,
    *,
    title: str,
    ships: int = 4,
    hull_every: int = 10,
    vessel: str = "mariner",
) -> Path:
    """Several rollouts (e.g. one per controller on one scenario) in one `.rrd`, each under its label;
    `vessel` gives the hull drawn (its length and beam) and the sign of its rudder angle."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream("vessel_env", recording_id=title)
    first = next(iter(rollouts.values()))
    duration = float(first["next", "t"].max()) if first.numel() else 0.0
    bounds = _track_bounds(rollouts.values(), ships)
    rec.save(path, default_blueprint=blueprint(duration, bounds))
    _log_scenery(rec, first, ships, bounds)
    # hulls are named on the map when the ships are apart: one controller, few ships (controllers on
    # one scenario sail on top of each other; the first plot's legend names every colour)
    labelled = len(rollouts) == 1 and min(ships, first.shape[0]) <= LABELLED_SHIPS
    n = 0
    for label, rollout in rollouts.items():
        n = _log_rollout(rec, rollout, label, ships, hull_every, n, vessel, labelled=labelled)
    rec.flush()
    rec.disconnect()
    return path


def _track_bounds(rollouts, ships: int, margin: float = 0.15) -> np.ndarray:
    """(2, 2) view-coordinate box around the drawn ships' tracks, `margin` of its size on each side."""
    points = []
    for rollout in rollouts:
        ship = rollout["next", "ship"][:ships]
        points.append(to_view(ship["x"].double().cpu().numpy().ravel(), ship["y"].double().cpu().numpy().ravel()))
    points = np.concatenate(points)
    lo, hi = points.min(0), points.max(0)
    pad = margin * max(float((hi - lo).max()), 500.0)
    return np.stack([lo - pad, hi + pad])


def _ship_course(data: TensorDictBase, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """North, east (m) and heading (rad) of ship `i` of a (B, T) rollout at its start and after every
    step: T + 1 values each."""
    return tuple(
        np.concatenate([data["ship", key][i, :1].double().numpy(), data["next", "ship", key][i].double().numpy()])
        for key in ("x", "y", "psi")
    )


def _entity_label(label: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in label).strip("_")


def _log_scenery(rec: rr.RecordingStream, rollout: TensorDictBase, ships: int, bounds: np.ndarray) -> None:
    """Paths, waypoints, a scale bar (0.5-50 km, ~1/5 of the map) and one arrow per distinct current
    (none in still water)."""
    data = rollout.detach().to("cpu")
    seen_paths, seen_currents = set(), set()
    curved = "path_pieces" in data.keys()  # noqa: SIM118 (a TensorDict has no __contains__)
    for i in range(min(ships, data.shape[0])):
        wps = data["waypoints"][i, 0].double().numpy()
        key = wps.round(3).tobytes()
        if key not in seen_paths:
            seen_paths.add(key)
            k = len(seen_paths) - 1
            line = path_polyline(wps, data["path_pieces"][i, 0].double().numpy() if curved else None)
            view = to_view(line[:, 0], line[:, 1])
            rec.log(f"map/path/{k}", rr.LineStrips2D([view], colors=[128, 128, 128]), static=True)
            view = to_view(wps[:, 0], wps[:, 1])
            rec.log(
                f"map/waypoints/{k}",
                rr.Points2D(view, radii=rr.Radius.ui_points(5.0), colors=[90, 90, 90]),
                static=True,
            )
        V_c, beta_c = float(data["current", "V_c"][i, 0]), float(data["current", "beta_c"][i, 0])
        if V_c > 0 and (round(V_c, 3), round(beta_c, 3)) not in seen_currents:
            seen_currents.add((round(V_c, 3), round(beta_c, 3)))
            arrow = 200.0 * V_c * np.array([math.sin(beta_c), -math.cos(beta_c)])  # 200 m per m/s
            origin = to_view(data["ship", "x"][i, :1].double().numpy(), data["ship", "y"][i, :1].double().numpy())
            rec.log(
                f"map/current/{len(seen_currents) - 1}",
                rr.Arrows2D(
                    origins=origin,
                    vectors=[arrow],
                    labels=[f"current {V_c:.2f} m/s towards {math.degrees(beta_c) % 360:.0f} deg"],
                    colors=[0, 120, 200],
                ),
                static=True,
            )
    # the bar in the bottom-left margin of the map's opening view (bounds: view coordinates, y down)
    extent = float((bounds[1] - bounds[0]).max())
    km = min(SCALE_BARS_KM, key=lambda length: abs(math.log(1000.0 * length / max(extent / 5, 1.0))))
    left, bottom = bounds[0, 0] + 0.04 * extent, bounds[1, 1] - 0.04 * extent
    bar = np.array([[left, bottom], [left + 1000.0 * km, bottom]])
    rec.log(
        "map/scale",
        rr.LineStrips2D([bar], colors=[0, 0, 0], radii=rr.Radius.ui_points(2.0), labels=[f"{km:g} km"]),
        static=True,
    )


def _log_rollout(
    rec: rr.RecordingStream,
    rollout: TensorDictBase,
    label: str,
    ships: int,
    hull_every: int,
    n: int,
    vessel: str,
    labelled: bool = True,
) -> int:
    """Track (drawn up to the current time), hull and plots of the first `ships` ships; the k-th ship
    drawn in the recording (counting from `n`) has the k-th PALETTE colour everywhere. The hull carries
    the ship's name when `labelled` (names of many ships overlap; hovering names any). Returns n + ships."""
    data = rollout.detach().to("cpu")
    nxt = data["next"]
    t = nxt["t"].double().numpy()
    series = {
        "y_e": nxt["y_e"].double().numpy(),
        "psi_tilde": np.degrees(nxt["psi_tilde"].double().numpy()),
        # the actual rudder in the command's sign (positive turns to starboard), deg
        "delta": VESSELS[vessel].rudder_sign * np.degrees(nxt["ship", "delta"].double().numpy()),
        "delta_c": np.degrees(data["action"][..., 0].double().numpy()),
    }
    rewards = {name: value.double().numpy() for name, value in nxt["reward_terms"].items()}
    drawn = min(ships, data.shape[0])
    # a ship's steps after its first `done` (left the corridor, non-finite) are void: not drawn
    alive_steps = alive_mask(data).sum(-1).tolist()
    if "measured" in nxt.keys():  # noqa: SIM118 (in a sea: the cross-track error the ship measures)
        series["measured_y_e"] = nxt["measured", "y_e"].double().numpy()
    # the disturbances each ship meets, drawn at its hull as it sails: a drifting current (a steady one
    # is the scenery's arrow), the wind and the sea, 200 m per m/s, 20 m per m/s and 100 m per m of Hs
    speed = "{what} {V:.2f} m/s towards {towards:.0f} deg"
    felt = []
    if "V_c_next" in nxt["current"].keys():  # noqa: SIM118 (a TensorDict has no __contains__)
        felt.append(("current", nxt["current", "V_c"], nxt["current", "beta_c"], 200.0, [0, 120, 200], speed))
    if "wind" in nxt.keys():  # noqa: SIM118
        felt.append(("wind", nxt["wind", "V_w"], nxt["wind", "beta_w"], 20.0, [120, 120, 120], speed))
    if "waves" in nxt.keys():  # noqa: SIM118
        sea = "{what} Hs {V:.1f} m towards {towards:.0f} deg"
        felt.append(("waves", nxt["waves", "Hs"], nxt["waves", "beta_wave"], 100.0, [0, 170, 170], sea))
    for i in range(drawn):
        steps = alive_steps[i]
        ship = f"{_entity_label(label)}/ship_{i}" if label else f"ship_{i}"
        name = f"{label} ship {i}" if label else f"ship {i}"
        color = PALETTE[(n + i) % len(PALETTE)]
        north, east, psi = _ship_course(data, i)
        track = to_view(north, east)
        for k in sorted({*range(0, steps, hull_every), steps - 1} - {-1}):  # and the last step drawn
            rec.set_time("sim_time", duration=float(t[i, k]))
            hull = hull_outline(north[k + 1], east[k + 1], psi[k + 1], vessel)
            rec.log(f"map/hull/{ship}", rr.LineStrips2D([hull], colors=[color], labels=[name] if labelled else None))
            rec.log(f"map/track/{ship}", rr.LineStrips2D([track[: k + 2]], colors=[color]))
            for what, size, towards, metres_per_unit, arrow_color, text in felt:
                V, beta = float(size[i, k]), float(towards[i, k])
                rec.log(
                    f"map/{what}/{ship}",
                    rr.Arrows2D(
                        origins=to_view(north[k + 1 : k + 2], east[k + 1 : k + 2]),
                        vectors=[metres_per_unit * V * np.array([math.sin(beta), -math.cos(beta)])],
                        labels=[text.format(what=what, V=V, towards=math.degrees(beta) % 360)],
                        colors=[arrow_color],
                    ),
                )
        times = rr.TimeColumn("sim_time", duration=t[i, :steps])
        for key, values in series.items():
            rec.log(f"plots/{key}/{ship}", rr.SeriesLines(colors=[color], names=[name]), static=True)
            rec.send_columns(
                f"plots/{key}/{ship}", indexes=[times], columns=rr.Scalars.columns(scalars=values[i, :steps])
            )
        for key, values in rewards.items():
            rec.log(f"plots/reward/{key}/{ship}", rr.SeriesLines(colors=[color], names=[name]), static=True)
            rec.send_columns(
                f"plots/reward/{key}/{ship}", indexes=[times], columns=rr.Scalars.columns(scalars=values[i, :steps])
            )
    return n + drawn


ANIMATION_WRITERS = {"gif": "pillow", "mp4": "ffmpeg"}  # matplotlib writer of each format


def animate_rollouts(
    rollouts: dict[str, TensorDictBase],
    path: str | Path,
    *,
    title: str,
    ships: int = 4,
    vessel: str = "mariner",
    every: float = 10.0,
    fps: int = 15,
) -> Path:
    """A map animation (GIF, or MP4 where ffmpeg is installed) of the first `ships` ships of each
    rollout: paths, tracks up to the frame's time and hulls (drawn 4x their size to be seen at map
    scale), one frame per `every` s of simulation time, one colour per ship as in the recordings."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, writers

    path = Path(path)
    if path.suffix.lstrip(".") not in ANIMATION_WRITERS:
        raise ValueError(f"{path.name}: an animation is a .gif or an .mp4 file")
    writer = ANIMATION_WRITERS[path.suffix.lstrip(".")]
    if not writers.is_available(writer):
        raise RuntimeError(f"{path.name}: matplotlib's {writer!r} writer is not available (install ffmpeg for mp4)")
    first = next(iter(rollouts.values())).detach().to("cpu")
    t = first["next", "t"][0].double().numpy()
    control = float(t[1] - t[0]) if len(t) > 1 else 1.0
    stride = max(1, round(every / control))
    bounds = _track_bounds(rollouts.values(), ships)
    fig, ax = plt.subplots(figsize=(7, 7))
    ax.set(xlim=bounds[:, 0], ylim=(-bounds[1, 1], -bounds[0, 1]), aspect="equal", xlabel="East (m)")
    ax.set_ylabel("North (m)")
    ax.grid(alpha=0.3)
    for i in range(min(ships, first.shape[0])):
        wps = first["waypoints"][i, 0].double().numpy()
        pieces = first["path_pieces"][i, 0].double().numpy() if "path_pieces" in first.keys() else None  # noqa: SIM118
        line = path_polyline(wps, pieces)
        ax.plot(line[:, 1], line[:, 0], color="0.6", lw=1)
    drawn = []  # (track line, hull line, north, east, psi, steps) per ship
    n = 0
    for label, rollout in rollouts.items():
        data = rollout.detach().to("cpu")
        steps = alive_mask(data).sum(-1).tolist()
        for i in range(min(ships, data.shape[0])):
            color = np.array(PALETTE[n % len(PALETTE)]) / 255
            north, east, psi = _ship_course(data, i)
            (track,) = ax.plot([], [], color=color, lw=1.2, label=f"{label} ship {i}".strip())
            (hull,) = ax.plot([], [], color=color, lw=1.5)
            drawn.append((track, hull, north, east, psi, steps[i]))
            n += 1
    ax.legend(fontsize=7, loc="upper right")
    stamp = ax.set_title(title)

    def frame(k: int):
        for track, hull, north, east, psi, steps in drawn:
            j = min(k * stride, steps)  # a ship that left the corridor stays where it left
            track.set_data(east[: j + 1], north[: j + 1])
            outline = hull_outline(north[j], east[j], psi[j], vessel, scale=4.0)  # view: (east, -north)
            hull.set_data(outline[:, 0], -outline[:, 1])
        stamp.set_text(f"{title}, t = {min(k * stride, len(t)) * control:.0f} s")
        return [artist for row in drawn for artist in row[:2]]

    frames = len(t) // stride + 1
    FuncAnimation(fig, frame, frames=frames, blit=False).save(path, writer=writer, fps=fps, dpi=80)
    plt.close(fig)
    return path
