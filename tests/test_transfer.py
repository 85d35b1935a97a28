"""Transfer between vessels: train.init_from, and the transfer study's zero-shot evaluation."""

from __future__ import annotations

import dataclasses
import json

import pytest
import torch
import yaml
from test_training import TINY, compose_cfg

from vessel_env.study.transfer import TransferConfig, agent_overrides, parse_target, run_target, transfer_study
from vessel_env.training.builders import make_agent, make_env
from vessel_env.training.checkpoint import init_from_run
from vessel_env.training.config import to_config
from vessel_env.training.trainer import train


@pytest.fixture(scope="module")
def mariner_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("mariner_run")
    train(compose_cfg([*TINY, "logger=none"]), output_dir=run)
    return run


def _weights(loss, prefix="actor_network_params"):
    return {k: v for k, v in loss.state_dict().items() if k.startswith(prefix) and not k.endswith(("_low", "_high"))}


def test_init_from_loads_the_networks_and_keeps_the_new_vessels_rudder_limit(mariner_run):
    cfg = to_config(compose_cfg([*TINY, "vessel=container", f"train.init_from={mariner_run}"]))
    env = make_env(cfg)
    agent = make_agent(cfg, env.action_spec_unbatched, env.fake_tensordict())
    source = torch.load(mariner_run / "checkpoints" / "last.pt", weights_only=True)["loss"]
    init_from_run(agent.loss, mariner_run)
    for key, value in _weights(agent.loss).items():
        torch.testing.assert_close(value, source[key])
    for key, value in _weights(agent.loss, "value_network_params").items():
        torch.testing.assert_close(value, source[key])
    high = agent.loss.state_dict()["actor_network_params.module.1.action_high"]
    assert float(high) == pytest.approx(env.base_env.vessel.delta_max)  # 10 deg, not the Mariner's 40


def test_init_from_refuses_another_observation_layout(mariner_run, tmp_path):
    with pytest.raises(ValueError, match=r"train\.init_from=.*observe_rudder=False"):
        train(compose_cfg([*TINY, "env.observe_rudder=true", f"train.init_from={mariner_run}"]), output_dir=tmp_path)
    with pytest.raises(ValueError, match=r"train\.init_from"):
        to_config(compose_cfg([*TINY, f"train.resume={mariner_run}", f"train.init_from={mariner_run}"]))
    with pytest.raises(ValueError, match=r"train\.init_from=.*: that run trained agent=ddpg, this one is agent=td3"):
        train(compose_cfg([*TINY, "agent=td3", f"train.init_from={mariner_run}"]), output_dir=tmp_path / "td3")


def test_a_run_started_from_another_trains_on_its_own_vessel(mariner_run, tmp_path):
    final = train(compose_cfg([*TINY, "vessel=tanker", "logger=none", f"train.init_from={mariner_run}"]), tmp_path)
    assert "return" in final
    assert "starting from" in (tmp_path / "train.log").read_text()


def test_transfer_study_zero_shot_tables(mariner_run, tmp_path):
    cfg = TransferConfig(
        runs=[str(mariner_run)],
        targets=["mariner:line", "tanker:curved"],
        finetune=False,
        eval_num_envs=2,
        eval_episode_length=50.0,
        compile=False,
    )
    results = transfer_study(cfg, tmp_path)
    assert results["trained_on"][mariner_run.name] == "mariner:line"
    assert set(results["zero_shot"][mariner_run.name]) == {"mariner:line", "tanker:curved"}
    assert set(results["los"]) == {"mariner:line", "tanker:curved"}
    saved = json.loads((tmp_path / "transfer.json").read_text())
    assert saved["zero_shot"] == json.loads(json.dumps(results["zero_shot"]))
    table = (tmp_path / "transfer.md").read_text()
    assert set(results["los_tuned"]) == {"mariner:line", "tanker:curved"}
    assert "LOS, tuned (each vessel:path's own)" in table and "LOS, 3 ship lengths" in table and "zero-shot" in table
    assert (tmp_path / "transfer.png").stat().st_size > 1000


def test_fine_tuning_rebuilds_the_source_runs_agent(mariner_run):
    """transfer's fine-tune trains the source run's agent with its settings (here DDPG's), on the target
    vessel's task: its gamma is the target's."""
    saved = yaml.safe_load((mariner_run / "config_resolved.yaml").read_text())["agent"]
    overrides = agent_overrides(saved)
    assert overrides[0] == "agent=ddpg" and not any(o.startswith("agent.gamma=") for o in overrides)
    source = to_config(compose_cfg(TINY)).agent
    for vessel, gamma in (("mariner", 0.99), ("tanker", 0.9957)):
        rebuilt = to_config(compose_cfg([f"vessel={vessel}", *overrides])).agent
        assert rebuilt == dataclasses.replace(source, gamma=gamma)


def test_targets_are_checked():
    assert parse_target("tanker:curved") == ("tanker", "curved")
    with pytest.raises(ValueError, match="targets"):
        parse_target("ferry:line")
    with pytest.raises(ValueError, match="runs"):
        TransferConfig(runs=[])
    with pytest.raises(ValueError, match="eval_episode_length must be a finite number of seconds > 0"):
        TransferConfig(runs=["x"], eval_episode_length=0.0)
    assert run_target({"env": {"path": {"turn_radius": 0.0}}}) == "mariner:line"
