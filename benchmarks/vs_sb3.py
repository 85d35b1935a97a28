"""Side by side: Stable-Baselines3 on the Gymnasium adapter vs this project's trainer.

    pip install -e ".[sb3]"          # stable-baselines3 + gymnasium (not needed by the core)
    python benchmarks/vs_sb3.py [--algo ddpg|td3|sac] [--frames 96000] [--ours-frames N ...] [--seeds 0 1]
        [--ours-agent PRESET] [--sb3-train-freq 1] [--learners sb3 ours] [--jobs 1] [--out DIR]

Every (learner, budget, seed) trains in a process of its own, so each pays its own compiling (a
second training in one process would reuse the first's compiled graphs) and no process setting
leaks from one to the next (a training of ours turns on flush-to-zero, `train.flush_denormal`);
`--jobs 2` runs two at a time, in the order given (each learner's seeds side by side). With
`--out`, each result is written to DIR/<label>_<seed>.json and a result already there is not
redone: the learners can run in separate invocations, and the table is printed from all results
present. `--ours-frames` trains ours for other budgets as well (each its own row, e.g. the default
run's 320,000 frames, or the least that reaches SB3's evaluation); the time ratio is printed per
budget.

Both learn the same task (the default EnvConfig, boundary reward, no current; SB3 on one ship
through `vessel_env.task.gym_env`, ours on the default 16 ships), for the same number of environment
steps, with the paper's hyperparameters: 400-300 ReLU actor and critic, Adam lr 1e-4 / 1e-3
(SB3 has one learning rate; a subclass gives its two optimisers the paper's two), tau 1e-3,
gamma 0.99, batch 64, replay 1e6, OU noise with the project's theta and sigma. SB3 runs its DDPG
as published: one gradient step per environment step (`--sb3-train-freq` changes that), one-step
targets. Ours runs its defaults (10-step targets, 1 update per 16 frames).

`--algo td3` and `--algo sac` race the same algorithm on both sides instead: SB3's TD3 against
`agent=td3`, or SB3's SAC against `agent=sac`, both sides with this project's preset. TD3: its two
learning rates, tau, batch, gamma, 5-step targets, no policy delay, the smoothing noise and its clip
(fractions of the rudder limit, so the same numbers on SB3's action in [-1, 1]) and OU noise of the
preset's sigma; SB3 has no pre-tanh penalty, ours keeps its preset's. SAC: its two learning rates, tau,
batch, gamma, 10-step targets, the initial entropy temperature, its alpha lr and its target entropy
on the action normalised to [-1, 1]. SB3 again does one gradient step per environment step, ours its
preset's 1 per 32 frames. The rows are labelled sb3-td3 / ours-td3 and sb3-sac / ours-sac. `--ours-agent`
races another preset of ours against the same SB3 learner (`--algo ddpg --ours-agent paper_nstep`: SB3's
DDPG with the paper's settings against our former default; rows ours-paper_nstep). Every
result in `--out` is tabled, so the races run into one directory give every ratio: each row of ours
against SB3's DDPG and, where present, against SB3 running the same algorithm.

Both final policies are scored by the same deterministic evaluation: the project's 16 fixed eval
scenarios (eval seed 2018), return and RMS y_e, with LOS on the same scenarios for reference (SAC: the
distribution's deterministic action, as exported).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from tempfile import TemporaryDirectory

import numpy as np
import torch
from hydra import compose, initialize_config_dir
from tensordict.nn import TensorDictModule

from vessel_env.task.guidance import los_policy
from vessel_env.task.rollout import episode_metrics, run_episode
from vessel_env.training.builders import make_env
from vessel_env.training.checkpoint import load_actor
from vessel_env.training.config import register_configs, to_config
from vessel_env.training.trainer import train

CONF = Path(__file__).resolve().parents[1] / "conf"


def compose_cfg(overrides: list[str]):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(config_name="config", overrides=["logger=none", "train.progress=false", *overrides])


ALGOS = ("ddpg", "td3", "sac")


def label_of(name: str, algo: str, frames: int, sb3_frames: int, agent: str | None = None) -> str:
    """A row's label: the learner (sb3, ours), -td3 / -sac for those (ours: -<agent> for another
    preset of the algorithm), _<frames> for ours at another budget."""
    preset = agent if name == "ours" and agent not in (None, algo) else algo
    label = name if preset == "ddpg" else f"{name}-{preset}"
    return label if frames == sb3_frames else f"{label}_{frames}"


def run_ours(frames: int, seed: int, algo: str) -> tuple[float, torch.nn.Module]:
    """Our trainer with `agent=<algo>` (an agent preset) for `frames` frames (whole iterations)."""
    cfg = to_config(compose_cfg([f"agent={algo}"]))
    cfg.train.num_threads = torch.get_num_threads()
    per_iteration = cfg.env.num_envs * int(cfg.env.episode_length / cfg.env.control_interval)
    iterations = max(1, frames // per_iteration)
    with TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        overrides = [
            f"agent={algo}",
            f"train.iterations={iterations}",
            f"train.seed={seed}",
            f"train.num_threads={cfg.train.num_threads}",
        ]
        train(compose_cfg([*overrides, "train.eval_interval=1000"]), tmp)
        wall = time.perf_counter() - t0
        actor = load_actor(Path(tmp) / "actor")
    return wall, actor


def scaled_gym_env(cfg, scale: np.ndarray):
    """One compiled Mariner ship (the Gymnasium adapter) whose observation is divided by `scale`: the
    same fixed scaling our actor and critic apply inside their networks."""
    import gymnasium as gym

    from vessel_env.task.gym_env import MarinerGymEnv

    return gym.wrappers.TransformObservation(
        MarinerGymEnv(env={"corridor": cfg.env.corridor}, compile=True),
        lambda obs: obs / scale,
        gym.spaces.Box(-np.inf, np.inf, shape=(6,), dtype=np.float32),
    )


def with_learning_rates(algorithm: type, rates: tuple[float, ...]) -> type:
    """An SB3 algorithm whose optimisers (in SB3's order: actor, critic, then the entropy
    coefficient's) get `rates` (SB3 sets one rate on all)."""

    class Preset(algorithm):
        def _update_learning_rate(self, optimizers) -> None:
            for opt, lr in zip(optimizers, rates, strict=False):
                for group in opt.param_groups:
                    group["lr"] = lr

    return Preset


def common_sb3_kwargs(cfg, seed: int, train_freq: int) -> dict:
    """The settings both SB3 learners take from the project's config."""
    agent = cfg.agent
    return {
        "learning_rate": agent.critic_lr,
        "buffer_size": cfg.train.buffer_size,
        "batch_size": agent.batch_size,
        "tau": agent.tau,
        "gamma": agent.gamma,
        "train_freq": train_freq,
        "gradient_steps": 1,
        "policy_kwargs": {"net_arch": {"pi": list(agent.actor_hidden), "qf": list(agent.critic_hidden)}},
        "seed": seed,
        "device": "cpu",
        "verbose": 0,
    }


def ou_noise(cfg, high: float):
    """SB3's OU noise (x += theta (mu - x) dt + sigma sqrt(dt) N) with the project's settings: it is added
    to the action scaled to [-1, 1], so the project's sigma in rad is divided by the 40 deg bound."""
    from stable_baselines3.common.noise import OrnsteinUhlenbeckActionNoise

    ex = cfg.exploration
    return OrnsteinUhlenbeckActionNoise(mean=np.zeros(1), sigma=ex.sigma / high * np.ones(1), theta=ex.theta, dt=ex.dt)


def run_sb3(frames: int, seed: int, train_freq: int, algo: str = "ddpg") -> tuple[float, torch.nn.Module]:
    """SB3's DDPG with the paper's settings (both learning rates), or SB3's TD3 with the settings of
    `agent=td3` (its preset, without our pre-tanh penalty), on the scaled observation."""
    from stable_baselines3 import DDPG, TD3

    cfg = to_config(compose_cfg([] if algo == "ddpg" else [f"agent={algo}"]))
    agent = cfg.agent
    scale = np.asarray(agent.observation_scale, dtype=np.float32)
    env = scaled_gym_env(cfg, scale)
    high = float(env.action_space.high[0])
    extra = {}
    if algo == "td3":
        extra = {
            "n_steps": agent.n_steps,
            "policy_delay": agent.policy_delay,
            # fractions of the rudder limit in ours, of SB3's action in [-1, 1] there: the same numbers
            "target_policy_noise": agent.policy_noise,
            "target_noise_clip": agent.noise_clip,
        }
    preset = with_learning_rates(DDPG if algo == "ddpg" else TD3, (agent.actor_lr, agent.critic_lr))
    noise = ou_noise(cfg, high)
    model = preset("MlpPolicy", env, action_noise=noise, **extra, **common_sb3_kwargs(cfg, seed, train_freq))
    t0 = time.perf_counter()
    model.learn(total_timesteps=frames)
    wall = time.perf_counter() - t0
    return wall, SB3Policy(model.actor.mu, high, torch.as_tensor(scale))


def run_sb3_sac(frames: int, seed: int, train_freq: int) -> tuple[float, torch.nn.Module]:
    """SB3's SAC with the settings of `agent=sac` (its preset), on the same scaled observation."""
    from stable_baselines3 import SAC

    cfg = to_config(compose_cfg(["agent=sac"]))
    agent = cfg.agent
    scale = np.asarray(agent.observation_scale, dtype=np.float32)
    env = scaled_gym_env(cfg, scale)
    high = float(env.action_space.high[0])
    preset_sac = with_learning_rates(SAC, (agent.actor_lr, agent.critic_lr, agent.alpha_lr))
    model = preset_sac(
        "MlpPolicy",
        env,
        n_steps=agent.n_steps,
        # SB3 squashes to [-1, 1] and rescales outside the policy: its entropy is the normalised action's
        ent_coef=f"auto_{agent.alpha_init}",
        target_entropy=float(agent.target_entropy),
        **common_sb3_kwargs(cfg, seed, train_freq),
    )
    t0 = time.perf_counter()
    model.learn(total_timesteps=frames)
    wall = time.perf_counter() - t0
    return wall, SB3SACPolicy(model.actor, high, torch.as_tensor(scale))


class SB3SACPolicy(torch.nn.Module):
    """SB3 SAC's deterministic action (tanh of the Gaussian's mean) on the raw observation, to +-40 deg."""

    def __init__(self, actor: torch.nn.Module, high: float, scale: torch.Tensor) -> None:
        super().__init__()
        self.actor, self.high = actor, high
        self.register_buffer("scale", scale)

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        flat = observation.reshape(-1, observation.shape[-1]) / self.scale
        action = self.actor(flat, deterministic=True)
        return self.high * action.reshape(*observation.shape[:-1], -1)


class SB3Policy(torch.nn.Module):
    """SB3's deterministic actor on the raw observation: scale in, [-1, 1] out to +-40 deg."""

    def __init__(self, mu: torch.nn.Module, high: float, scale: torch.Tensor) -> None:
        super().__init__()
        self.mu, self.high = mu, high
        self.register_buffer("scale", scale)

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return self.high * self.mu(observation / self.scale)


def score(policy: torch.nn.Module, eval_env, seed: int) -> dict:
    module = TensorDictModule(policy, in_keys=["observation"], out_keys=["action"])
    return episode_metrics(run_episode(eval_env, module, seed=seed))


def run_one(
    name: str, algo: str, frames: int, seed: int, sb3_train_freq: int, threads: int, saved: Path, agent: str
) -> None:
    """Train and score one learner in this process (ours with `agent`); the row goes to `saved`."""
    register_configs()
    torch.set_num_threads(threads)
    cfg = to_config(compose_cfg([]))
    eval_env = make_env(cfg, num_envs=cfg.eval.num_envs, seed=cfg.eval.seed)
    if name == "ours":
        wall, policy = run_ours(frames, seed, agent)
    elif algo == "sac":
        wall, policy = run_sb3_sac(frames, seed, sb3_train_freq)
    else:
        wall, policy = run_sb3(frames, seed, sb3_train_freq, algo)
    with torch.no_grad():
        m = score(policy, eval_env, cfg.eval.seed)
    saved.parent.mkdir(parents=True, exist_ok=True)
    saved.write_text(json.dumps((saved.stem.rsplit("_", 1)[0], seed, wall, m["return"], m["rms_y_e"])))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=96_000, help="environment steps of SB3 (and ours)")
    parser.add_argument(
        "--ours-frames", type=int, nargs="+", default=None, help="environment steps of ours (default: --frames)"
    )
    parser.add_argument("--algo", choices=ALGOS, default="ddpg", help="the algorithm both sides run")
    parser.add_argument(
        "--ours-agent", default=None, help="ours' agent preset (default: --algo), e.g. paper_nstep against SB3's DDPG"
    )
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--sb3-train-freq", type=int, default=1, help="SB3 env steps per gradient step")
    parser.add_argument("--threads", type=int, default=1, help="torch threads for both learners")
    parser.add_argument("--learners", nargs="+", default=["sb3", "ours"], choices=["sb3", "ours"])
    parser.add_argument("--jobs", type=int, default=1, help="trainings at once (one process each)")
    parser.add_argument("--out", type=Path, default=None, help="keep per-run results here (resumable)")
    parser.add_argument("--one", nargs=3, metavar=("LEARNER", "FRAMES", "SEED"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:  # a child process: one training
        name, frames, seed = args.one
        agent = args.ours_agent or args.algo
        run_one(name, args.algo, int(frames), int(seed), args.sb3_train_freq, args.threads, args.out, agent)
        return
    with TemporaryDirectory() as tmp:
        race(args, args.out or Path(tmp))


def race(args: argparse.Namespace, out: Path) -> None:
    register_configs()
    torch.set_num_threads(args.threads)
    cfg = to_config(compose_cfg([]))
    eval_env = make_env(cfg, num_envs=cfg.eval.num_envs, seed=cfg.eval.seed)
    los = episode_metrics(run_episode(eval_env, los_policy(), seed=cfg.eval.seed))
    ours_frames = args.ours_frames or [args.frames]
    print(
        f"env steps: SB3 {args.frames}, ours {ours_frames}; "
        f"eval: {cfg.eval.num_envs} fixed scenarios (seed {cfg.eval.seed})"
    )
    print(f"LOS on the same scenarios: return {los['return']:.1f}, RMS y_e {los['rms_y_e']:.1f} m\n")
    runs = [("sb3", args.frames), *(("ours", frames) for frames in ours_frames)]
    jobs = []  # (learner, frames, seed, result file), in the order of the table
    for name, frames in runs:
        for seed in args.seeds:
            label = label_of(name, args.algo, frames, args.frames, args.ours_agent)
            jobs.append((name, frames, seed, out / f"{label}_{seed}.json"))

    def launch(job) -> None:
        name, frames, seed, saved = job
        cmd = [sys.executable, __file__, "--one", name, str(frames), str(seed), "--out", str(saved)]
        cmd += ["--algo", args.algo, "--sb3-train-freq", str(args.sb3_train_freq), "--threads", str(args.threads)]
        cmd += ["--ours-agent", args.ours_agent] if args.ours_agent else []
        subprocess.run(cmd, check=True)

    todo = [job for job in jobs if job[0] in args.learners and not job[3].exists()]
    with ThreadPoolExecutor(args.jobs) as pool:
        list(pool.map(launch, todo))

    print(f"{'learner':>12} {'seed':>4} {'wall s':>8} {'return':>8} {'RMS y_e m':>10}")
    # this invocation's rows first, then any other race's results in the same directory
    ours = [job[3] for job in jobs if job[3].exists()]
    others = sorted(set(out.glob("*.json")) - set(ours))
    rows = [tuple(json.loads(path.read_text())) for path in [*ours, *others]]
    for row in rows:
        print(f"{row[0]:>12} {row[1]:>4} {row[2]:>8.0f} {row[3]:>8.1f} {row[4]:>10.1f}")
    print()
    labels = list(dict.fromkeys(r[0] for r in rows))
    for label in labels:
        sel = [r for r in rows if r[0] == label]
        print(
            f"{label:>12} mean: wall {np.mean([r[2] for r in sel]):.0f} s, return {np.mean([r[3] for r in sel]):.1f}, "
            f"RMS y_e {np.mean([r[4] for r in sel]):.1f} m"
        )
    wall = {label: np.mean([r[2] for r in rows if r[0] == label]) for label in labels}
    for label in (x for x in labels if x.startswith("ours")):
        same = next((f"sb3-{algo}" for algo in ALGOS[1:] if label.startswith(f"ours-{algo}")), "sb3")
        for sb3 in dict.fromkeys(("sb3", same)):
            if sb3 in wall:
                print(f"time ratio {sb3} / {label}: {wall[sb3] / wall[label]:.1f}x")


if __name__ == "__main__":
    main()
