"""The rerun recordings, read back with rerun's own RRD reader: what is drawn, and how."""

from __future__ import annotations

import pytest
from rerun.chunk import RrdReader
from torchrl.envs import InitTracker, TransformedEnv

from vessel_env import CurrentConfig, EnvConfig, MarinerPathEnv
from vessel_env.study.recording import record_rollouts
from vessel_env.task.guidance import los_policy
from vessel_env.task.rollout import alive_mask, run_episode


def _columns(path) -> dict[str, dict[str, bool]]:
    """entity path -> {component name: static?}"""
    out: dict[str, dict[str, bool]] = {}
    for col in RrdReader(path).store().schema().component_columns():
        out.setdefault(col.entity_path, {})[col.component] = col.is_static
    return out


def _rollout(kind: str):
    env = MarinerPathEnv(EnvConfig(num_envs=2, episode_length=20, sub_step=0.5), current=CurrentConfig(kind=kind))
    return run_episode(TransformedEnv(env, InitTracker()), los_policy(), seed=1)


@pytest.mark.parametrize(("kind", "arrows"), [("fixed", 1), ("none", 0)])
def test_recording_draws_scale_colours_and_a_track_that_grows_with_time(kind, arrows, tmp_path):
    roll = _rollout(kind)
    cols = _columns(record_rollouts({"LOS": roll, "ILOS": roll}, tmp_path / "x.rrd", title="x", ships=2, hull_every=5))
    assert "/map/scale" in cols and "LineStrips2D:labels" in cols["/map/scale"]
    # one current arrow per distinct current (all ships share it here), none in still water
    assert sum(e.startswith("/map/current/") for e in cols) == arrows
    for controller in ("LOS", "ILOS"):
        for i in (0, 1):
            track = cols[f"/map/track/{controller}/ship_{i}"]
            assert not track["LineStrips2D:strips"]  # drawn up to the current time, not all at once
            assert "LineStrips2D:colors" in track and "LineStrips2D:colors" in cols[f"/map/hull/{controller}/ship_{i}"]
            for plot in ("y_e", "psi_tilde", "delta", "delta_c", "reward/boundary", "reward/rudder_rate"):
                series = cols[f"/plots/{plot}/{controller}/ship_{i}"]
                assert series["SeriesLines:colors"] and series["SeriesLines:names"]  # one colour per ship


def test_hull_and_path_follow_the_vessel_and_the_path_kind():
    """The container's hull is 175 m long (the Mariner's 160.9 m); a curved path is drawn along its arcs."""
    import math

    import numpy as np
    import torch

    from vessel_env import PathConfig
    from vessel_env.ships.hull import hull_outline
    from vessel_env.study.recording import path_polyline
    from vessel_env.task.path import fillet_pieces

    for vessel, length in (("mariner", 160.93), ("container", 175.0), ("tanker", 304.8)):
        hull = hull_outline(0.0, 0.0, 0.0, vessel)
        assert np.ptp(-hull[:, 1]) == pytest.approx(length)  # along North (view y is -north)
    waypoints = np.array([[0.0, 0.0], [3000.0, 0.0], [3000.0, 3000.0]])
    PathConfig(kind="waypoints", waypoints=waypoints.tolist(), turn_radius=1000.0)  # a valid path
    pieces = fillet_pieces(torch.tensor(waypoints)[None], 1000.0)[0].numpy()
    line = path_polyline(waypoints, pieces)
    assert len(line) > 20
    # every drawn point of the arc lies on the 1 km circle around (2000, 1000)
    on_arc = (line[:, 0] > 2000.0 + 1e-6) & (line[:, 1] < 1000.0 - 1e-6)
    radius = np.hypot(line[on_arc, 0] - 2000.0, line[on_arc, 1] - 1000.0)
    np.testing.assert_allclose(radius, 1000.0, rtol=1e-9)
    assert on_arc.sum() >= math.floor(500 * math.pi / 50) - 1
    assert path_polyline(waypoints, None) is waypoints  # straight legs: the waypoints themselves


def _blueprint_values(path, component: str) -> list:
    """Every logged value of a blueprint component (e.g. "TimeAxis:view_range"), one per view."""
    reader = RrdReader(path)
    values = []
    for chunk in reader.store(store=reader.blueprints()[0]).stream().to_chunks():
        batch = chunk.to_record_batch()
        if component in batch.schema.names:
            values += [v[0] for v in batch.column(component).to_pylist()]
    return values


def _rows(path, entity: str) -> int:
    """Time-indexed rows of an entity (its static style row not counted)."""
    chunks = RrdReader(path).store().stream().to_chunks()
    return sum(c.num_rows for c in chunks if str(c.entity_path) == entity and not c.is_static)


def test_recording_opens_on_the_whole_episode_and_stops_a_ship_where_it_left(tmp_path):
    """The plots open on 0..episode end; a ship that left the corridor is drawn up to there, not
    through the void steps after it; one legend (the first plot's); hulls named for one controller."""
    env = MarinerPathEnv(EnvConfig(num_envs=3, episode_length=30, sub_step=0.5, corridor=95.0))
    roll = run_episode(TransformedEnv(env, InitTracker()), los_policy(), seed=5)
    alive = alive_mask(roll).sum(-1).tolist()
    assert min(alive) < roll.shape[1] == max(alive)  # with this seed ship 0 stays, ships 1 and 2 leave
    path = record_rollouts({"": roll}, tmp_path / "x.rrd", title="x", ships=3, hull_every=5)
    end_ns = round(float(roll["next", "t"].max()) * 1e9)
    assert _blueprint_values(path, "TimeAxis:view_range") == [{"start": 0, "end": end_ns}] * 7  # every plot
    assert sorted(_blueprint_values(path, "PlotLegend:visible")) == [False] * 6 + [True]
    for i, steps in enumerate(alive):
        assert _rows(path, f"/plots/y_e/ship_{i}") == steps
    assert "LineStrips2D:labels" in _columns(path)["/map/hull/ship_0"]
    two = record_rollouts({"LOS": roll, "ILOS": roll}, tmp_path / "y.rrd", title="y", ships=3)
    assert "LineStrips2D:labels" not in _columns(two)["/map/hull/LOS/ship_0"]  # they sail on top of each other


def test_animation_has_a_frame_per_interval(tmp_path):
    from PIL import Image

    from vessel_env.study.recording import animate_rollouts

    roll = _rollout("fixed")  # 20 control steps of 1 s
    gif = animate_rollouts({"LOS": roll}, tmp_path / "a.gif", title="a", ships=2, every=5.0)
    with Image.open(gif) as image:
        assert image.n_frames == 20 // 5 + 1
    with pytest.raises(ValueError, match=r"a\.avi: an animation is a \.gif or an \.mp4 file"):
        animate_rollouts({"LOS": roll}, tmp_path / "a.avi", title="a")


def test_a_drifting_current_the_wind_and_the_sea_are_drawn_at_each_ship_as_it_sails(tmp_path):
    """Arrows at the hull, changing with time, labelled with speed (m/s) or height (m) and direction; the
    scenery's one static arrow is for a steady current. In a sea the measured cross-track error is plotted."""
    from vessel_env import WavesConfig, WindConfig

    env = MarinerPathEnv(
        EnvConfig(num_envs=2, episode_length=20, sub_step=0.5),
        current=CurrentConfig(kind="gauss_markov"),
        wind=WindConfig(kind="gusty"),
        waves=WavesConfig(kind="jonswap"),
    )
    roll = run_episode(TransformedEnv(env, InitTracker()), los_policy(), seed=1)
    cols = _columns(record_rollouts({"LOS": roll}, tmp_path / "x.rrd", title="x", ships=2, hull_every=5))
    for what in ("current", "wind", "waves"):
        for i in (0, 1):
            assert f"/plots/measured_y_e/LOS/ship_{i}" in cols
            arrow = cols[f"/map/{what}/LOS/ship_{i}"]
            assert not arrow["Arrows2D:vectors"] and not arrow["Arrows2D:labels"]  # over time, not static
