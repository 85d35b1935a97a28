"""The fused collection step, the compiled control step and the compile fallback."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import warnings
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from test_training import CONF, TINY
from torchrl.collectors import Collector
from torchrl.modules import OrnsteinUhlenbeckProcessModule

from vessel_env import CurrentConfig, EnvConfig, MarinerPathEnv, PathConfig, RewardConfig
from vessel_env.compiling import CompileFallbackWarning, compile_or_eager, graph_budget
from vessel_env.task.env import observed_extras
from vessel_env.task.path import active_segment
from vessel_env.training.builders import actor_backbone, make_actor, make_env, make_exploration
from vessel_env.training.collection import COLLECTED_KEYS, FusedCollector
from vessel_env.training.config import annealing_frames, register_configs, to_config
from vessel_env.training.overrides import AnnealedOU

ROOT = Path(__file__).resolve().parents[1]
# short episodes, a narrow corridor (terminations, so partial resets), random current and paths
SHORT = ["env.num_envs=4", "env.episode_length=40", "env.corridor=30", "current=random"]


def _cfg(overrides):
    register_configs()
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return to_config(compose(config_name="config", overrides=[*TINY, *overrides]))


def _two_iterations(collect, env, ou, frames):
    torch.manual_seed(1)
    env.base_env.set_seed(3)
    first = collect()
    ou.step(frames)
    return first, collect()


def _fused_and_torchrl(compile_fused: bool, extra: tuple[str, ...] = ()):
    short = [o for o in SHORT if not (o.startswith("current=") and any(e.startswith("current=") for e in extra))]
    cfg = _cfg([*short, *extra])
    torch.manual_seed(0)
    env = make_env(cfg)
    extras = observed_extras(cfg.env)
    actor = make_actor(cfg.agent, env.action_spec_unbatched, "cpu", extras=extras)
    exploration, ou = make_exploration(actor, cfg.exploration, env.action_spec_unbatched, annealing_frames(cfg))
    frames = 4 * 40
    collector = Collector(env, exploration, frames_per_batch=frames, total_frames=-1, reset_at_each_iter=True)
    batches = iter(collector)
    reference = _two_iterations(lambda: next(batches), env, ou, frames)
    collector.shutdown()
    ou.eps.fill_(1.0)
    env2 = make_env(cfg)
    fused = FusedCollector(env2, actor_backbone(actor), env2.action_spec_unbatched, ou, compile=compile_fused)
    return reference, _two_iterations(fused.collect, env2, ou, frames)


# the previous command carried as state: observed, and penalised on its change
COMMAND = ("env.observe_previous_action=true", "reward.rudder_rate_on=command", "reward.c_delta_dot=0.01")
# the drifting current: its samples carried from step to step, its draws from the env's generator
DRIFT = ("current=gauss_markov", "current.speed_diffusion=0.05", "current.direction_diffusion_deg=3")
WIND = ("wind=gusty", "wind.speed_min=5", "wind.speed_max=20")  # carried with the current, its draws after
WAVES = ("waves=jonswap", "waves.Hs_min=1", "waves.Hs_max=4")  # the sea's phases carried, its draws at resets


@pytest.mark.parametrize(
    "extra",
    [(), COMMAND, (*DRIFT, *WIND, *WAVES)],
    ids=["default", "previous-command", "drifting-current-wind-waves"],
)
def test_fused_collection_equals_torchrl_collector(extra):
    """Eagerly, the same transitions as Collector(env, actor + OU, reset_at_each_iter=True)."""
    reference, fused = _fused_and_torchrl(compile_fused=False, extra=extra)
    assert reference[0]["next", "terminated"].sum() > 4  # partial resets happened
    for ref, ours in zip(reference, fused, strict=True):
        assert ours.shape == ref.shape == (4, 40)
        for key in COLLECTED_KEYS:
            assert torch.equal(ours[key], ref[key]), key


@pytest.mark.slow
@pytest.mark.parametrize("extra", [(), COMMAND], ids=["default", "previous-command"])
def test_compiled_fused_collection_matches_torchrl_collector(extra):
    reference, fused = _fused_and_torchrl(compile_fused=True, extra=extra)
    for ref, ours in zip(reference, fused, strict=True):
        for key in COLLECTED_KEYS:
            if ref[key].dtype == torch.bool:
                assert torch.equal(ours[key], ref[key]), key
            else:
                torch.testing.assert_close(ours[key], ref[key], rtol=1e-5, atol=1e-4)


def test_annealed_ou_steps_like_torchrls_module():
    spec = make_env(_cfg([])).action_spec_unbatched
    kwargs = {"spec": spec, "eps_init": 1.0, "eps_end": 0.2, "annealing_num_steps": 1000}
    ours, theirs = AnnealedOU(**kwargs), OrnsteinUhlenbeckProcessModule(**kwargs)
    for frames in (1, 250, 400, 600):  # the last step reaches eps_end
        ours.step(frames)
        theirs.step(frames)
        torch.testing.assert_close(ours.eps, theirs.eps, rtol=0, atol=1e-5)
    assert ours.eps.item() == pytest.approx(0.2)


def test_active_segment_selects_like_a_gather():
    waypoints = torch.randn(5, 4, 2)
    k = torch.tensor([0, 1, 2, 1, 0])
    p0, p1 = active_segment(waypoints, k)
    torch.testing.assert_close(p0, waypoints[torch.arange(5), k], rtol=0, atol=0)
    torch.testing.assert_close(p1, waypoints[torch.arange(5), k + 1], rtol=0, atol=0)


@pytest.mark.slow
@pytest.mark.parametrize("command", [False, True], ids=["default", "previous-command-drifting-current"])
def test_compiled_env_step_matches_eager_through_switches_terminations_and_resets(command):
    """env.compile changes nothing but speed: waypoint switches, corridor exits, partial resets (and
    the carried state: the previous command, observed and penalised, with commands that change every
    step, under a drifting current)."""
    path = PathConfig(kind="waypoints", waypoints=[[0.0, 0.0], [600.0, 0.0], [600.0, 1500.0]], switch_radius=200.0)
    rolls = []
    for compile_step in (False, True):
        env = MarinerPathEnv(
            EnvConfig(
                num_envs=8,
                path=path,
                corridor=60.0,
                episode_length=150.0,
                compile=compile_step,
                observe_previous_action=command,
            ),
            reward=RewardConfig(c_delta_dot=0.01, rudder_rate_on="command" if command else "actual"),
            current=CurrentConfig(kind="gauss_markov" if command else "random", direction_diffusion_deg=3.0),
            seed=5,
        )
        torch.manual_seed(0)
        # alternate hard-over commands: some ships leave the corridor, the rest switch segment
        policy_steps = torch.tensor([0.3, -0.3, 0.05, -0.05, 0.0, 0.1, -0.2, 0.02]).unsqueeze(-1)
        td = env.reset()
        out = []
        for k in range(150):
            sign = (-1) ** (k // 7) if command else 1
            td, td_next = env.step_and_maybe_reset(td.set("action", sign * policy_steps.clone()))
            out.append(td.clone())
            td = td_next
        rolls.append(torch.stack(out, 1))
    eager, compiled = rolls
    assert eager["next", "terminated"].any() and (eager["next", "wp_index"] == 1).any()
    for key in ("terminated", "truncated", "done", "wp_index"):
        assert torch.equal(eager["next", key], compiled["next", key]), key
    for key in ("observation", "reward", "y_e", "t", ("ship", "delta"), ("current", "beta_c")):
        torch.testing.assert_close(eager["next", key], compiled["next", key], rtol=1e-5, atol=1e-3)
    if command:
        assert eager["next", "current", "beta_c"].std(1).min() > 0.01  # the current drifted


def test_compile_failure_falls_back_to_eager_with_one_warning():
    def broken_backend(gm, example_inputs):
        raise RuntimeError("no C++ compiler on this platform")

    fn = compile_or_eager(lambda x: torch.sin(x) * 2, "a test function", backend=broken_backend)
    x = torch.linspace(0, 1, 5)
    with pytest.warns(CompileFallbackWarning, match=r"a test function .*no C\+\+ compiler"):
        torch.testing.assert_close(fn(x), torch.sin(x) * 2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        torch.testing.assert_close(fn(x), torch.sin(x) * 2)  # eager from now on, silently


def test_more_graphs_than_dynamos_recompile_limit_fall_back_to_eager():
    """A process with envs of many vessels, paths or ship counts: past the limit, eager with a warning."""
    fn = compile_or_eager(lambda x: x * 2 + 1, "a test function")
    with torch._dynamo.config.patch(recompile_limit=1):
        assert fn(torch.ones(2)).tolist() == [3.0, 3.0]
        with pytest.warns(CompileFallbackWarning, match=r"a test function .*recompile_limit=1"):
            assert fn(torch.ones(3, dtype=torch.float64)).tolist() == [3.0, 3.0, 3.0]


def test_a_graph_budget_keeps_that_many_graphs_compiled_and_never_lowers_the_limit():
    """graph_budget (the studies' many envs in one process): within it, graphs past the former limit
    still compile; outside it the limit is as before, and a smaller budget never lowers it."""
    fn = compile_or_eager(lambda x: x * 3, "a budgeted function")
    with torch._dynamo.config.patch(recompile_limit=1):
        with graph_budget(3), warnings.catch_warnings():
            warnings.simplefilter("error", CompileFallbackWarning)
            for dtype in (torch.float32, torch.float64, torch.int64):  # three graphs of one function
                assert fn(torch.ones(2, dtype=dtype)).tolist() == [3, 3]
        assert torch._dynamo.config.recompile_limit == 1
        with graph_budget(0):
            assert torch._dynamo.config.recompile_limit == 1


def test_graph_break_is_a_compile_failure_not_a_silent_split():
    def with_break(x):
        torch._dynamo.graph_break()
        return x + 1

    fn = compile_or_eager(with_break, "a function with a graph break")
    with pytest.warns(CompileFallbackWarning, match="graph break"):
        assert fn(torch.zeros(2)).tolist() == [1.0, 1.0]


WHILE_LOOP_GRAPH = """
import sys
import torch
from torch._dynamo.utils import counters
from torch._higher_order_ops.while_loop import while_loop
from vessel_env.compiling import INDUCTOR_OPTIONS

x = torch.ones(4)
for c in map(float, sys.argv[1:]):
    def f(x, c=c):  # three steps of x -> c x + 1: the constant lives in the loop's body graph
        i = torch.zeros((), dtype=torch.int64)
        return while_loop(lambda i, x: i < 3, lambda i, x: (i + 1, x * c + 1.0), (i, x.clone()))[1]
    torch._dynamo.reset()
    print(torch.compile(f, fullgraph=True, dynamic=False, options=INDUCTOR_OPTIONS)(x)[0].item())
print(counters["inductor"]["fxgraph_cache_hit"], counters["inductor"]["fxgraph_cache_miss"])

class Relu(torch.autograd.Function):  # a custom autograd.Function, as the compiled update's CompiledReLU
    @staticmethod
    def forward(x):
        return torch.relu(x)

    @staticmethod
    def setup_context(ctx, inputs, output):
        ctx.save_for_backward(output)

    @staticmethod
    def backward(ctx, grad):
        return grad * ctx.saved_tensors[0].sign()

counters.clear()
w = torch.linspace(-1.0, 1.0, 4, requires_grad=True)
torch.compile(lambda w: Relu.apply(w * 2.0).sum(), fullgraph=True)(w).backward()
aot = counters["aot_autograd"]
print(w.grad.tolist(), aot["autograd_cache_hit"], aot["autograd_cache_bypass"])
"""


def test_a_while_loop_graph_is_cached_on_disk_by_its_body(tmp_path):
    """The control step's `while_loop` is kept in Inductor's on-disk cache (INDUCTOR_OPTIONS): graphs
    whose loop bodies differ only by a constant are two entries (no false hit), and a new process
    finds both, with the same results. A training graph with a custom autograd.Function is kept in
    AOTAutograd's cache (vessel_env.compiling): not bypassed, found by the new process, same gradient."""
    env = {**os.environ, "TORCHINDUCTOR_CACHE_DIR": str(tmp_path / "inductor"), "PYTHONPATH": str(ROOT)}

    def run(*constants: str) -> list[str]:
        done = subprocess.run(
            [sys.executable, "-c", WHILE_LOOP_GRAPH, *constants], capture_output=True, text=True, env=env, timeout=300
        )
        assert done.returncode == 0, done.stderr[-2000:]
        return done.stdout.splitlines()

    # 1 -> 3 -> 7 -> 15 with c = 2; 1 -> 4 -> 13 -> 40 with c = 3
    gradient = str([0.0, 0.0, 2.0, 2.0])  # d/dw sum(relu(2 w)) at w = -1, -1/3, 1/3, 1
    first = run("2", "3")  # two misses: the bodies' constants are in the key; the autograd graph stored
    assert first == ["15.0", "40.0", "0 2", f"{gradient} 0 0"], first
    again = run("3", "2")  # two hits in a new process, and the autograd graph's
    assert again == ["40.0", "15.0", "2 0", f"{gradient} 1 0"], again


def test_training_reports_where_the_time_went(tmp_path):
    from vessel_env.training.run import PHASES
    from vessel_env.training.trainer import train

    final = train(_cfg([]), output_dir=tmp_path)
    split = final["time_split_s"]
    assert set(split) == {*PHASES, "other"}
    assert split["compile"] == 0.0  # TINY is eager
    assert min(split[p] for p in ("collection", "updates", "evaluation")) > 0
    assert sum(split.values()) == pytest.approx(final["wall_time_s"], rel=1e-6)
    assert final["frames_per_s_collection"] > 0 and final["updates_per_s"] > 0
    assert math.isfinite(final["return"])


def test_warm_up_changes_no_random_stream():
    """The compile warm-ups run a step but leave the env's and torch's generators as they were."""
    cfg = _cfg(SHORT)
    batches = []
    for warm in (False, True):
        torch.manual_seed(0)
        env = make_env(cfg)
        actor = make_actor(cfg.agent, env.action_spec_unbatched, "cpu")
        _, ou = make_exploration(actor, cfg.exploration, env.action_spec_unbatched, annealing_frames(cfg))
        collector = FusedCollector(env, actor_backbone(actor), env.action_spec_unbatched, ou, compile=False)
        if warm:
            collector.warm_up()
        batches.append(collector.collect())
    for key in COLLECTED_KEYS:
        assert torch.equal(batches[0][key], batches[1][key]), key


@pytest.mark.slow
@pytest.mark.parametrize("vessel", ["container", "tanker"])
def test_compiled_step_matches_eager_for_the_other_vessels_on_a_curved_path(vessel):
    """The compiled control step of the container / tanker through arcs, piece switches and resets,
    observing the path ahead (as path=curved does); the container ship in a sea, the tanker in a gusty wind."""
    from vessel_env.task.config import VesselConfig, WavesConfig, WindConfig

    path = PathConfig(kind="waypoints", waypoints=[[0.0, 0.0], [800.0, 0.0], [800.0, 1500.0]], turn_radius=300.0)
    rolls = []
    for compile_step in (False, True):
        env = MarinerPathEnv(
            EnvConfig(
                num_envs=4,
                path=path,
                corridor=60.0,
                episode_length=120.0,
                compile=compile_step,
                observe_path_preview=True,
                sub_step=0.5,  # the same loop body compiled; 2 RK4 steps a control step cut the eager run's time
            ),
            current=CurrentConfig(kind="random"),
            vessel=VesselConfig(name=vessel),
            wind=WindConfig(kind="gusty", speed_max=20.0) if vessel == "tanker" else None,
            waves=WavesConfig(kind="jonswap", Hs_min=1.0, Hs_max=2.0) if vessel == "container" else None,
            seed=5,
        )
        action = torch.tensor([0.17, -0.17, 0.05, 0.0]).unsqueeze(-1)
        td = env.reset()
        out = []
        for _ in range(120):
            td, td_next = env.step_and_maybe_reset(td.set("action", action.clone()))
            out.append(td.clone())
            td = td_next
        rolls.append(torch.stack(out, 1))
    eager, compiled = rolls
    assert (eager["next", "wp_index"] >= 1).any()  # some ship reached the arc
    for key in ("terminated", "truncated", "done", "wp_index"):
        assert torch.equal(eager["next", key], compiled["next", key]), key
    for key in ("observation", "reward", "y_e", "t", ("ship", "delta"), ("ship", "n")):
        torch.testing.assert_close(eager["next", key], compiled["next", key], rtol=1e-5, atol=1e-3)
    if vessel == "container":  # the sea moved on and was measured alike
        for key in (("waves", "phase"), ("measured", "y_e"), ("measured", "psi_tilde")):
            torch.testing.assert_close(eager["next", key], compiled["next", key], rtol=1e-5, atol=1e-3)
