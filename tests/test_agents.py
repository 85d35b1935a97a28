"""The agent group: agent=ddpg (the default), agent=paper and agent=td3 through the whole pipeline."""

from __future__ import annotations

import signal
import warnings

import pytest
import torch
from hydra.errors import ConfigCompositionException
from interrupting import signal_at
from test_training import TINY, compose_cfg, read_metrics
from torchrl.objectives import TD3Loss

from vessel_env.compiling import CompileFallbackWarning
from vessel_env.training import trainer as trainer_module
from vessel_env.training.builders import REPLAY_KEYS, make_agent, make_env, make_replay_buffer
from vessel_env.training.checkpoint import load_actor
from vessel_env.training.config import TD3Config, to_config
from vessel_env.training.run import Progress, TrainingInterrupted
from vessel_env.training.trainer import train


def test_td3_composes_with_its_own_keys_and_refuses_ddpgs():
    agent = to_config(compose_cfg(["agent=td3", "agent.policy_delay=3"])).agent
    assert isinstance(agent, TD3Config)
    assert (agent.policy_noise, agent.noise_clip, agent.policy_delay, agent.preactivation_penalty) == (0.2, 0.5, 3, 0.0)
    with pytest.raises(ConfigCompositionException, match=r"agent\.policy_noise"):  # a TD3 key on DDPG
        compose_cfg(["agent=ddpg", "agent.policy_noise=0.1"])


@pytest.mark.parametrize(
    ("override", "match"),
    [
        ("agent.preactivation_penalty=0.01", r"agent.preactivation_penalty is DDPG's .* must be 0 with agent=td3"),
        ("agent.policy_delay=0", "agent.policy_delay must be >= 1"),
        ("agent.policy_noise=-0.1", "agent.policy_noise must be >= 0"),
        ("agent.noise_clip=nan", "agent.noise_clip must be finite"),
    ],
)
def test_bad_td3_settings_are_named_before_training(override, match, tmp_path, monkeypatch):
    monkeypatch.setattr(trainer_module, "make_env", lambda *a, **k: pytest.fail("an env was built"))
    with pytest.raises(ValueError, match=match):
        train(compose_cfg([*TINY, "agent=td3", override]), output_dir=tmp_path)


def test_td3_steps_the_actor_and_the_targets_on_every_policy_delay_th_update():
    cfg = to_config(compose_cfg([*TINY, "agent=td3", "agent.batch_size=8"]))
    env = make_env(cfg)
    agent = make_agent(cfg, env.action_spec_unbatched, env.fake_tensordict())
    assert isinstance(agent.loss, TD3Loss) and agent.loss.num_qvalue_nets == 2
    # the smoothing noise in rad: fractions of the Mariner's 40 deg limit
    assert agent.loss.policy_noise == pytest.approx(0.2 * 0.6981317) and agent.loss.noise_clip == pytest.approx(
        0.349066
    )
    buffer = make_replay_buffer(100, "cpu", torch.Generator().manual_seed(0))
    buffer.extend(env.rollout(6, break_when_any_done=False).reshape(-1).select(*REPLAY_KEYS))
    steps = {"actor": 0, "critic": 0, "targets": 0}
    for name, obj in (("actor", agent.opt_actor), ("critic", agent.opt_critic), ("targets", agent.target_updater)):
        original = obj.step
        obj.step = lambda original=original, name=name: (steps.__setitem__(name, steps[name] + 1), original())[1]
    progress = Progress(iteration=1)
    trainer_module._update(agent.loss, agent, buffer, 5, cfg, progress)  # updates 0..4: actor at 0, 2, 4
    assert steps == {"actor": 3, "critic": 5, "targets": 3}
    trainer_module._update(agent.loss, agent, buffer, 3, cfg, progress)  # updates 5..7: actor at 6
    assert steps == {"actor": 4, "critic": 8, "targets": 4} and progress.updates == 8


@pytest.mark.slow
def test_td3_trains_compiled_resumes_exactly_and_exports(tmp_path):
    """The compiled TD3 update (its smoothing noise drawn inside the compiled loss) through a SIGTERM
    and `train.resume`, against the same run left alone; then the exported actor."""
    run = [
        *[o for o in TINY if not o.startswith(("env.compile", "train.compile_update", "train.iterations"))],
        "agent=td3",
        "env.compile=true",
        "train.compile_update=true",
        "train.iterations=4",
        "agent.updates_per_frame=1",
        "train.eval_interval=2",
        "logger=none",
    ]
    with warnings.catch_warnings():
        warnings.simplefilter("error", CompileFallbackWarning)  # TD3Loss compiles: no eager fallback
        final = train(compose_cfg(run), output_dir=tmp_path / "full")
        with pytest.MonkeyPatch.context() as patch:
            signal_at(patch.setattr, signal.SIGTERM, "updates", 2)
            with pytest.raises(TrainingInterrupted):
                train(compose_cfg(run), output_dir=tmp_path / "cut")
        train(compose_cfg([*run, f"train.resume={tmp_path / 'cut'}"]), output_dir=tmp_path / "cut")
    assert final["updates"] == 4 * 12
    full, resumed = read_metrics(tmp_path / "full"), read_metrics(tmp_path / "cut")
    assert [{**r, "wall_time_s": None} for r in resumed] == [{**r, "wall_time_s": None} for r in full]
    actor = load_actor(tmp_path / "full" / "actor")
    command = actor(torch.zeros(3, 6))
    assert command.shape == (3, 1) and (command.abs() <= 0.6981318).all()
