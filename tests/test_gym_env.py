"""The single-ship Gymnasium adapter: Gymnasium's own checker, and the same physics as the batched env."""

from __future__ import annotations

import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

from vessel_env import EnvConfig, MarinerPathEnv
from vessel_env.task.gym_env import MarinerGymEnv

SHORT = {"episode_length": 12.0, "sub_step": 0.5}


def test_passes_gymnasiums_env_checker():
    check_env(MarinerGymEnv(env=SHORT), skip_render_check=True)
    check_env(MarinerGymEnv(env=SHORT, render_mode="rgb_array"))


def test_make_by_id_after_importing_the_package():
    code = "import gymnasium as gym, vessel_env; print(gym.make('MarinerPath-v0').observation_space.shape)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "(6,)"


def test_stepping_an_ended_episode_raises_until_reset():
    env = MarinerGymEnv(env={**SHORT, "episode_length": 3.0})
    env.reset(seed=0)
    for _ in range(3):
        *_, truncated, _ = env.step(np.zeros(1, np.float32))
    assert truncated
    with pytest.raises(RuntimeError, match="episode has ended"):
        env.step(np.zeros(1, np.float32))
    env.reset(seed=0)
    env.step(np.zeros(1, np.float32))


def test_render_draws_the_ship_on_its_path():
    env = MarinerGymEnv(env=SHORT, render_mode="rgb_array")
    env.reset(seed=1)
    for _ in range(5):
        env.step(np.array([0.2], np.float32))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[-1] == 3
    red = (frame[..., 0] > 180) & (frame[..., 1] < 80) & (frame[..., 2] < 80)
    assert red.sum() > 20  # the hull outline is drawn
    assert MarinerGymEnv(env=SHORT).render() is None
    with pytest.raises(ValueError, match="render_mode"):
        MarinerGymEnv(render_mode="human")


def test_registered_with_gymnasium_make():
    env = gym.make("vessel_env.task.gym_env:MarinerPath-v0", env=SHORT, reward={"kind": "gaussian"})
    obs, info = env.reset(seed=3)
    assert obs.shape == (6,) and obs.dtype == np.float32 and set(info) >= {"y_e", "psi_tilde", "t"}
    assert env.unwrapped.task.reward_cfg.kind.value == "gaussian"


def test_episode_matches_the_batched_env_step_for_step():
    """Same seed, same actions: the adapter's trajectory is MarinerPathEnv's (one ship)."""
    gym_env = MarinerGymEnv(env=SHORT)
    obs, _ = gym_env.reset(seed=7)
    batched = MarinerPathEnv(EnvConfig(num_envs=1, **SHORT), seed=7)
    td = batched.reset()
    np.testing.assert_allclose(obs, td["observation"][0].numpy())
    actions = np.linspace(-0.5, 0.5, 12, dtype=np.float32)
    for k, a in enumerate(actions):
        obs, reward, terminated, truncated, info = gym_env.step(np.array([a]))
        td["action"] = torch.tensor([[a]])
        td = batched.step(td)
        nxt = td["next"]
        np.testing.assert_allclose(obs, nxt["observation"][0].numpy())
        assert reward == pytest.approx(float(nxt["reward"]))
        assert info["y_e"] == pytest.approx(float(nxt["y_e"]))
        assert truncated == (k == len(actions) - 1) and not terminated
        td = nxt


def test_bad_actions_are_named():
    env = MarinerGymEnv(env=SHORT)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(1, dtype=np.float32))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan], dtype=np.float32))
    with pytest.raises(ValueError, match="one rudder command"):
        env.step(np.zeros(2, dtype=np.float32))
