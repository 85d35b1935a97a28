"""Training throughput: DDPG update steps/s, collection frames/s, end-to-end training.

    python benchmarks/train_throughput.py [--updates 1000] [--iterations 3] [--threads 0]

1. Update steps/s at batch 64, 256, 1024 through the project's update path
   (`trainer._update`: TensorDictReplayBuffer.sample -> DDPGLoss (+ pre-tanh penalty) -> fused
   Adam x2 -> SoftUpdate), eager and compiled as `train.compile_update=true` does, next
   to a plain-PyTorch DDPG update of the same networks on the same data: tensors indexed with
   randint, the same TD target (10-step, gamma^n), fused Adam and one foreach lerp. Candidates are
   timed in alternating blocks of 100 updates (one `_update` call per block: the replay draw of
   SAMPLE_CHUNK = 100 batches and the once-per-call loss check are paid as in training, where one
   call makes 1000 updates). The ratio plain-rate / project-rate is the time
   overhead of the TorchRL path.
2. Collection frames/s, one iteration of the default training (16 ships x 1000 steps) with the
   actor and OU noise in the loop: the trainer's FusedCollector (one compiled call per step), and
   TorchRL's Collector over the same compiled env with `compile_policy=True` for comparison.
3. End-to-end: the default training for a few iterations (frames/s and updates/s from its metrics).
"""

from __future__ import annotations

import argparse
import copy
import time
from dataclasses import replace
from pathlib import Path
from tempfile import TemporaryDirectory

import torch
from hydra import compose, initialize_config_dir
from torchrl.collectors import Collector

from vessel_env.training.builders import (
    MULTISTEP_KEYS,
    REPLAY_KEYS,
    make_actor,
    make_agent,
    make_collector,
    make_env,
    make_exploration,
    make_multistep,
    make_replay_buffer,
)
from vessel_env.training.config import annealing_frames, register_configs, to_config
from vessel_env.training.run import Progress
from vessel_env.training.trainer import SAMPLE_CHUNK, _update, train

CONF = Path(__file__).resolve().parents[1] / "conf"


def config(overrides: list[str]):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return to_config(compose(config_name="config", overrides=["logger=none", "train.progress=false", *overrides]))


def filled_buffer(cfg, env, actor, ou):
    """A replay buffer holding one collected iteration (n-step postprocessed, as in training)."""
    batch = make_collector(env, actor, ou, cfg).collect()
    postproc = make_multistep(cfg.agent)
    if postproc is not None:
        batch = postproc(batch)
    keys = REPLAY_KEYS + (MULTISTEP_KEYS if cfg.agent.n_steps > 1 else ())
    buffer = make_replay_buffer(100_000, "cpu", torch.Generator().manual_seed(0))
    buffer.extend(batch.select(*keys).reshape(-1))
    return buffer


def collection_rates(cfg, env, actor, exploration, ou, iterations: int = 2) -> dict:
    """Frames/s of the FusedCollector and of TorchRL's Collector (compiled policy), after a warm-up."""
    fused = make_collector(env, actor, ou, cfg)
    frames = fused.frames_per_batch
    torchrl = Collector(
        env, exploration, frames_per_batch=frames, total_frames=-1, reset_at_each_iter=True, compile_policy=True
    )
    batches = iter(torchrl)
    candidates = {"FusedCollector": fused.collect, "TorchRL Collector, compiled policy": lambda: next(batches)}
    for collect in candidates.values():
        collect()  # compiles
    elapsed = dict.fromkeys(candidates, 0.0)
    for _ in range(iterations):
        for name, collect in candidates.items():
            t0 = time.perf_counter()
            collect()
            elapsed[name] += time.perf_counter() - t0
    torchrl.shutdown()
    return {name: iterations * frames / seconds for name, seconds in elapsed.items()}


class PlainDDPG:
    """The same DDPG update in plain PyTorch: no TensorDict, no functional parameter swapping."""

    def __init__(self, actor, critic, buffer, cfg, high: float) -> None:
        agent = cfg.agent
        self.actor_net = copy.deepcopy(actor[0].module)  # scale -> MLP (pre-tanh)
        self.critic_net = copy.deepcopy(critic.module)
        self.actor_target = copy.deepcopy(self.actor_net).requires_grad_(False)
        self.critic_target = copy.deepcopy(self.critic_net).requires_grad_(False)
        self.high = high
        self.opt_actor = torch.optim.Adam(self.actor_net.parameters(), lr=agent.actor_lr, fused=True)
        self.opt_critic = torch.optim.Adam(self.critic_net.parameters(), lr=agent.critic_lr, fused=True)
        self.sources = [*self.actor_net.parameters(), *self.critic_net.parameters()]
        self.targets = [*self.actor_target.parameters(), *self.critic_target.parameters()]
        data = buffer[: len(buffer)]
        self.o, self.a = data["observation"], data["action"]
        self.o2, self.r = data["next", "observation"], data["next", "reward"]
        self.nonterminal = (~data["next", "terminated"]).float()
        steps = data.get("steps_to_next_obs", None)
        self.discount = agent.gamma ** (steps.float().view_as(self.r) if steps is not None else torch.ones_like(self.r))
        self.tau, self.penalty, self.batch = agent.tau, agent.preactivation_penalty, agent.batch_size
        self.g = torch.Generator().manual_seed(0)

    def policy(self, net, obs):
        return self.high * torch.tanh(net(obs))

    def update(self) -> None:
        i = torch.randint(len(self.o), (self.batch,), generator=self.g)
        o, a, o2, r = self.o[i], self.a[i], self.o2[i], self.r[i]
        with torch.no_grad():
            y = r + self.discount[i] * self.nonterminal[i] * self.critic_target(o2, self.policy(self.actor_target, o2))
        loss_value = (self.critic_net(o, a) - y).pow(2).mean()
        # the actor's loss must not reach the critic (DDPGLoss uses detached value params): freeze
        # the critic for that forward, then one backward for both losses
        self.critic_net.requires_grad_(False)
        pre = self.actor_net(o)
        loss_actor = -self.critic_net(o, self.high * torch.tanh(pre)).mean() + self.penalty * pre.pow(2).mean()
        self.critic_net.requires_grad_(True)
        self.opt_critic.zero_grad(set_to_none=True)
        self.opt_actor.zero_grad(set_to_none=True)
        (loss_value + loss_actor).backward()
        self.opt_critic.step()
        self.opt_actor.step()
        with torch.no_grad():
            torch._foreach_lerp_(self.targets, self.sources, self.tau)


def interleaved_rates(fns: dict, n: int, block: int = SAMPLE_CHUNK) -> dict:
    """Updates/s of each fn(k) (k updates per call), timed in alternating blocks of `block` updates.

    Alternating the candidates block by block exposes them to the same machine state (frequency,
    neighbours, allocator): on this 2-core VM a single timing drifted by +-15 % from one minute to
    the next, far more than the differences being measured.
    """
    for fn in fns.values():
        fn(max(block // 5, 2))  # warm-up
    elapsed = dict.fromkeys(fns, 0.0)
    for _ in range(max(n // block, 1)):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            fn(block)
            elapsed[name] += time.perf_counter() - t0
    return {name: max(n // block, 1) * block / seconds for name, seconds in elapsed.items()}


def project_update(cfg, buffer_data, compiled: bool):
    """fn(k): k updates through `trainer._update`, on networks, optimisers and a buffer of its own.

    The eager and the compiled candidate must not share one loss module: calling the module eagerly
    between compiled calls cost the compiled one ~15 % here (1.34x instead of 1.13-1.17x).
    Returns (fn, actor, critic, buffer, action bound).
    """
    cfg = replace(cfg, train=replace(cfg.train, compile_update=compiled))
    env = make_env(cfg)
    torch.manual_seed(0)  # the same initial networks for every candidate
    agent = make_agent(cfg, env.action_spec_unbatched, env.fake_tensordict())  # as train() builds it
    buffer = make_replay_buffer(100_000, "cpu", torch.Generator().manual_seed(0))
    buffer.extend(buffer_data)
    progress = Progress()

    def run(k: int) -> None:
        _update(agent.loss_fn, agent, buffer, k, cfg, progress)

    if compiled:
        t0 = time.perf_counter()
        run(2)
        print(f"       (compiling the loss took {time.perf_counter() - t0:.0f} s)")
    return run, agent.actor, agent.critic, buffer, float(env.action_spec_unbatched.space.high.reshape(-1)[0])


def update_rates(cfg, buffer_data, n: int, compiled: bool = False) -> dict:
    """Updates/s of the project's update path (eager, and compiled if asked) and of PlainDDPG."""
    project, actor, critic, buffer, high = project_update(cfg, buffer_data, compiled=False)
    plain = PlainDDPG(actor, critic, buffer, cfg, high)

    def plain_run(k: int) -> None:
        for _ in range(k):
            plain.update()

    fns = {"project": project, "plain": plain_run}
    if compiled:
        fns["compiled"] = project_update(cfg, buffer_data, compiled=True)[0]
    return interleaved_rates(fns, n)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--updates", type=int, default=1000, help="updates per candidate at each batch size")
    parser.add_argument("--iterations", type=int, default=3, help="iterations of the end-to-end training")
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0: torch's default)")
    parser.add_argument("--no-compile", action="store_true", help="skip the compiled-update timings")
    args = parser.parse_args()
    register_configs()
    if args.threads:
        torch.set_num_threads(args.threads)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads")

    cfg = config([])
    env = make_env(cfg)
    actor = make_actor(cfg.agent, env.action_spec_unbatched, "cpu")
    exploration, ou = make_exploration(actor, cfg.exploration, env.action_spec_unbatched, annealing_frames(cfg))
    buffer = filled_buffer(cfg, env, actor, ou)
    data = buffer[: len(buffer)]

    print("\n1. DDPG update steps/s (paper networks, 10-step targets, pre-tanh penalty)")
    print(f"{'batch':>6} {'project /s':>11} {'plain /s':>9} {'time ratio':>11} {'compiled /s':>12} {'ratio':>6}")
    for batch in (64, 256, 1024):
        bcfg = config([f"agent.batch_size={batch}"])
        n = args.updates if batch < 1024 else max(args.updates // 4, SAMPLE_CHUNK)
        rates = update_rates(bcfg, data, n, compiled=not args.no_compile)
        ups, plain, comp = rates["project"], rates["plain"], rates.get("compiled", float("nan"))
        print(f"{batch:>6} {ups:>11.0f} {plain:>9.0f} {plain / ups:>10.2f}x {comp:>12.0f} {plain / comp:>5.2f}x")

    print(f"\n2. collection with the actor + OU noise in the loop ({cfg.env.num_envs} ships, compiled env)")
    for name, fps in collection_rates(cfg, env, actor, exploration, ou).items():
        print(f"   {name:<36} {fps:>9,.0f} frames/s")

    with TemporaryDirectory() as tmp:
        final = train(
            compose_default([f"train.iterations={args.iterations}", "train.eval_interval=1000"]), output_dir=tmp
        )
    wall = final["wall_time_s"]
    print(
        f"\n3. default training, {args.iterations} iterations: {final['frames'] / wall:,.0f} frames/s, "
        f"{final['updates'] / wall:,.0f} updates/s end to end ({wall:.0f} s incl. compile and evaluation)"
    )


def compose_default(overrides: list[str]):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(config_name="config", overrides=["logger=none", "train.progress=false", *overrides])


if __name__ == "__main__":
    main()
