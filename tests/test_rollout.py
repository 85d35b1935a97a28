"""`run_episode`'s direct stepping of the ship env equals TorchRL's `env.rollout`, key for key and bit for bit."""

from __future__ import annotations

import pytest
import torch
from test_collection import SHORT, _cfg
from torchrl.envs import Compose, InitTracker, StepCounter, TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type

from vessel_env.task.env import observed_extras
from vessel_env.task.guidance import GuidanceConfig, GuidanceKind, los_policy, path_key
from vessel_env.task.rollout import direct_rollout, run_episode, steps_directly
from vessel_env.task.sse import SSECompensatedPolicy
from vessel_env.training.builders import make_actor, make_env


def _torchrl_rollout(env, policy, seed: int):
    base = env.base_env if isinstance(env, TransformedEnv) else env
    base.set_seed(seed)
    td = env.reset()
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        steps = base.env_cfg.steps_per_episode
        return env.rollout(steps, policy, tensordict=td, auto_reset=False, break_when_any_done=False)


def _assert_identical(ours, ref) -> None:
    assert ours.batch_size == ref.batch_size
    keys, ref_keys = set(ours.keys(True, True)), set(ref.keys(True, True))
    assert keys == ref_keys, keys ^ ref_keys
    for key in sorted(ref_keys, key=str):
        a, b = ours.get(key), ref.get(key)
        assert a.dtype == b.dtype and a.shape == b.shape, key
        assert torch.equal(a, b), key


def _policy(name: str, cfg, env):
    """The trained actor (deterministic or stochastic), LOS, ILOS on SIMmariner's reference model, or
    the actor behind steady-state-error compensation: every kind of policy the project evaluates."""
    torch.manual_seed(0)
    actor = make_actor(cfg.agent, env.action_spec_unbatched, "cpu", extras=observed_extras(cfg.env))
    vessel, path = cfg.vessel.name.value, path_key(cfg.env.path)
    return {
        "actor": lambda: actor,
        "LOS": lambda: GuidanceConfig(kind=GuidanceKind.tuned).policy(vessel, path, cfg.env.control_interval),
        "ILOS-reference": lambda: los_policy(kappa=0.5, reference_model=True, vessel=vessel),
        "actor+SSE": lambda: SSECompensatedPolicy(actor, k_i=0.05, limit=10.0, control_interval=1.0, band=20.0),
    }[name]()


COMMAND = ("env.observe_previous_action=true", "reward.rudder_rate_on=command", "reward.c_delta_dot=0.01")


# SHORT: a 30 m corridor and random current, so ships terminate and are reset part-way
@pytest.mark.parametrize(
    ("extra", "policies"),
    [
        ((), ("actor", "LOS", "ILOS-reference", "actor+SSE")),
        (("path=curved",), ("actor", "LOS")),
        (("vessel=tanker", "env.observe_rudder=true"), ("LOS",)),
        (COMMAND, ("actor",)),
        (("agent=sac", "exploration=policy"), ("actor",)),
    ],
    ids=["line", "curved", "tanker-rudder", "previous-command", "sac"],
)
def test_direct_rollout_is_torchrls_rollout(extra, policies):
    cfg = _cfg([*SHORT, *extra])
    env = make_env(cfg, seed=5)
    assert steps_directly(env)
    terminated = 0
    for name in policies:
        policy = _policy(name, cfg, env)
        ref = _torchrl_rollout(env, policy, seed=11)
        _assert_identical(run_episode(env, policy, seed=11), ref)
        terminated += int(ref["next", "terminated"].any())
    if extra == ():  # the bare env too (no InitTracker: no is_init entries)
        actor = _policy("actor", cfg, env)
        _assert_identical(run_episode(env.base_env, actor, seed=11), _torchrl_rollout(env.base_env, actor, seed=11))
    assert terminated > 0  # a partial reset was exercised


def test_other_envs_take_torchrls_rollout():
    cfg = _cfg(SHORT)
    env = make_env(cfg)
    assert not steps_directly(TransformedEnv(env.base_env, StepCounter()))
    assert not steps_directly(TransformedEnv(env.base_env, InitTracker(init_key="first")))
    counted = TransformedEnv(env.base_env, Compose(InitTracker(), StepCounter()))
    assert not steps_directly(counted)
    rollout = run_episode(counted, los_policy(), seed=1)
    assert rollout["next", "step_count"][:, -1].max() > 0  # the transform ran: TorchRL's rollout


def test_direct_rollout_needs_no_more_steps_than_asked():
    cfg = _cfg(SHORT)
    env = make_env(cfg)
    env.base_env.set_seed(2)
    with torch.no_grad():
        out = direct_rollout(env, los_policy(), env.reset(), 1)
    assert out.batch_size == torch.Size([4, 1]) and ("next", "reward") in out.keys(True, True)
