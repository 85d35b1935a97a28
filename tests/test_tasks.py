"""Each vessel's task (start distribution, corridor, episode length, discount): the Mariner's exactly as the
paper's, the tanker's the Mariner's in its own units, and every entry point using the vessel's."""

from __future__ import annotations

import pytest
from test_training import compose_cfg

from vessel_env.ships.vessels import VESSELS
from vessel_env.study.los_tuning import TuneLOSConfig, check_study_settings
from vessel_env.study.transfer import target_env
from vessel_env.task.config import VESSEL_TASKS, EnvConfig
from vessel_env.training.config import to_config

TASK_KEYS = ("start_cross_track_max", "start_heading_error_max_deg", "corridor", "episode_length")


def _task(env) -> tuple[float, ...]:
    return tuple(getattr(env, k) for k in TASK_KEYS)


def test_the_mariners_task_is_the_papers_and_the_container_keeps_it():
    assert _task(EnvConfig()) == (100.0, 45.0, 500.0, 1000.0)
    for name in ("mariner", "container"):
        assert _task(VESSEL_TASKS[name]) == (100.0, 45.0, 500.0, 1000.0)
        assert _task(to_config(compose_cfg([f"vessel={name}"])).env) == (100.0, 45.0, 500.0, 1000.0)


def test_the_tankers_task_is_the_mariners_in_its_lengths_and_yaw_time_constants():
    tanker, mariner = VESSELS["tanker"], VESSELS["mariner"]
    task = VESSEL_TASKS["tanker"]
    assert task.start_cross_track_max == pytest.approx(100.0 * tanker.length / mariner.length, abs=0.05)
    assert task.corridor == pytest.approx(500.0 * tanker.length / mariner.length, abs=0.05)
    assert task.episode_length == pytest.approx(1000.0 * tanker.nomoto_T / mariner.nomoto_T, abs=0.5)
    assert task.start_heading_error_max_deg == 25.0  # what the tanker recovers from (vessel_env.study.recovery)
    assert _task(to_config(compose_cfg(["vessel=tanker"])).env) == _task(task)
    # an env.* override still wins over the vessel's task
    cfg = to_config(compose_cfg(["vessel=tanker", "env.episode_length=1000", "env.corridor=600"]))
    assert (cfg.env.episode_length, cfg.env.corridor) == (1000.0, 600.0)
    assert cfg.env.start_cross_track_max == task.start_cross_track_max


@pytest.mark.parametrize("agent", ["ddpg", "paper", "sac"])
def test_the_discount_horizon_is_the_mariners_in_a_slower_vessels_yaw_time_constant(agent):
    horizon = 1 / (1 - 0.99)  # s: the paper's gamma at the 1 s control step
    tanker = VESSELS["tanker"].nomoto_T / VESSELS["mariner"].nomoto_T
    assert VESSEL_TASKS["tanker"].gamma == pytest.approx(1 - 1 / (horizon * tanker), abs=5e-5)  # 0.9957
    assert VESSEL_TASKS["mariner"].gamma == VESSEL_TASKS["container"].gamma == 0.99  # a faster one keeps 0.99
    for name in ("mariner", "container", "tanker"):
        assert to_config(compose_cfg([f"agent={agent}", f"vessel={name}"])).agent.gamma == VESSEL_TASKS[name].gamma
    assert to_config(compose_cfg([f"agent={agent}", "vessel=tanker", "agent.gamma=0.99"])).agent.gamma == 0.99
    assert "gamma" not in VESSEL_TASKS["tanker"].env_values()


def test_python_users_get_a_vessels_task_and_a_bad_name_is_refused():
    env = EnvConfig.for_vessel("tanker", num_envs=3, corridor=1200.0)
    assert env.num_envs == 3 and env.corridor == 1200.0 and env.episode_length == VESSEL_TASKS["tanker"].episode_length
    with pytest.raises(ValueError, match=r"vessel.name must be one of .* got .ferry."):
        EnvConfig.for_vessel("ferry")


def test_los_tuning_and_transfer_run_on_the_vessels_task(tmp_path):
    cfg = TuneLOSConfig(vessel="tanker")
    assert cfg.task == VESSEL_TASKS["tanker"].env_values()
    assert TuneLOSConfig(vessel="tanker", episode_length=900.0).task["episode_length"] == 900.0
    with pytest.raises(ValueError, match=r"episode_length must be finite and > 0 s, got -1\.0"):
        TuneLOSConfig(episode_length=-1.0)

    class Study:  # the part of an Optuna study that check_study_settings uses
        def __init__(self):
            self.user_attrs = {}

        def set_user_attr(self, key, value):
            self.user_attrs[key] = value

    study = Study()
    check_study_settings(study, TuneLOSConfig(vessel="tanker", episode_length=1000.0))
    with pytest.raises(ValueError, match=r"was started with .*episode_length=1000\.0"):
        check_study_settings(study, cfg)  # a study of another task is not resumed

    config = {"env": {}, "reward": {"kind": "boundary"}, "current": {"kind": "none"}}
    env = target_env("tanker:line", config, num_envs=2, seed=0).base_env
    assert _task(env.env_cfg) == _task(VESSEL_TASKS["tanker"])
    assert target_env("tanker:line", config, 2, 0, episode_length=50.0).base_env.env_cfg.episode_length == 50.0


def test_the_gymnasium_adapter_completes_a_dict_from_the_vessels_task():
    from vessel_env.task.gym_env import MarinerGymEnv

    env = MarinerGymEnv(env={"corridor": 1200.0}, vessel={"name": "tanker"}).task.env_cfg
    assert env.corridor == 1200.0 and env.episode_length == VESSEL_TASKS["tanker"].episode_length
    given = MarinerGymEnv(env=EnvConfig(), vessel={"name": "tanker"}).task.env_cfg  # an EnvConfig is as given
    assert _task(given) == (100.0, 45.0, 500.0, 1000.0)


def test_the_tankers_curved_task_anneals_its_exploration_over_the_first_12_of_its_36_iterations():
    """The noise falls to its end over the first 12 of the 36 iterations on the tanker's curved paths (the
    442944 frames its study annealed over), over the whole run elsewhere; exploration.annealing_frames,
    where given, wins."""
    from vessel_env.training.config import annealing_frames, frames_per_iteration

    tanker_curved = to_config(compose_cfg(["vessel=tanker", "path=curved"]))
    assert tanker_curved.train.iterations == 36 and annealing_frames(tanker_curved) == 442944
    for overrides, share in (
        (["vessel=tanker", "path=curved"], 1 / 3),
        (["vessel=tanker"], 1.0),
        (["vessel=container", "path=curved"], 1.0),
        ([], 1.0),
    ):
        cfg = to_config(compose_cfg(overrides))
        assert annealing_frames(cfg) == round(share * cfg.train.iterations * frames_per_iteration(cfg)), overrides
    given = to_config(compose_cfg(["vessel=tanker", "path=curved", "exploration.annealing_frames=1000"]))
    assert annealing_frames(given) == 1000


def test_the_containers_exploration_noise_is_the_mariners_share_of_its_rudder():
    """vessel=container scales the OU noise's sigma by 0.25 (its +-10 deg rudder over the Mariner's +-40),
    for every agent with OU noise; the Mariner and the tanker keep 1; an override wins; an agent that
    samples its policy takes none. A container run saved before the key existed resumes only when told
    its scale, and the refusal names the key."""
    from omegaconf import OmegaConf

    from vessel_env.training.builders import make_env, make_exploration
    from vessel_env.training.config import annealing_frames
    from vessel_env.training.run import check_resume_config

    def ou_sigma(cfg):
        env = make_env(cfg, num_envs=1)
        _, ou = make_exploration(lambda td: td, cfg.exploration, env.action_spec_unbatched, annealing_frames(cfg))
        return ou.ou.sigma

    for agent, sigma in (("ddpg", 0.294), ("paper", 0.2), ("td3", 0.163)):
        for vessel, scale in (("mariner", 1.0), ("container", 0.25), ("tanker", 1.0)):
            cfg = to_config(compose_cfg([f"agent={agent}", f"vessel={vessel}"]))
            assert cfg.exploration.sigma_scale == VESSEL_TASKS[vessel].exploration_scale == scale
            assert ou_sigma(cfg) == sigma * scale, (agent, vessel)
    assert VESSEL_TASKS["container"].exploration_scale == VESSELS["container"].delta_max / VESSELS["mariner"].delta_max
    assert ou_sigma(to_config(compose_cfg(["vessel=container", "exploration.sigma_scale=1"]))) == 0.294
    assert to_config(compose_cfg(["agent=sac", "vessel=container"])).exploration.sigma_scale is None
    with pytest.raises(ValueError, match=r"exploration\.sigma_scale: OU noise settings"):
        to_config(compose_cfg(["agent=sac", "exploration.sigma_scale=0.5"]))
    with pytest.raises(ValueError, match=r"exploration\.sigma_scale must be > 0"):
        to_config(compose_cfg(["exploration.sigma_scale=0"]))
    cfg = to_config(compose_cfg(["vessel=container"]))
    saved = OmegaConf.to_container(OmegaConf.structured(cfg), enum_to_str=True)
    del saved["exploration"]["sigma_scale"]
    with pytest.raises(ValueError, match=r"exploration\.sigma_scale: 1\.0 -> 0\.25"):
        check_resume_config(saved, cfg, "old_run")
    check_resume_config(saved, to_config(compose_cfg(["vessel=container", "exploration.sigma_scale=1"])), "old_run")
