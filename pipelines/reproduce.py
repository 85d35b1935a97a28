"""The reproduction in one command: train every variant over several seeds, evaluate, write the report.

python pipelines/reproduce.py                    # study=main: Table 1, claims 1, 3, 4, figures (~36 min, 2 cores)
python pipelines/reproduce.py study=rudder       # claim 2: the rudder-penalty sweep (~40 min, 2 cores)
python pipelines/reproduce.py study=disturbances # every vessel and path, trained calm or disturbed, in each condition
python pipelines/reproduce.py 'seeds=[0,1]' 'train_overrides=[train.iterations=10]' train_root=outputs/quick

Every training is `pipelines/train.py` with the variant's overrides and `train.seed=<seed>` (see
vessel_env/study/reproduction.py: main_variants, rudder_variants; vessel_env/study/robustness.py),
run as a subprocess into <train_root>/<variant>/seed_<seed>, `parallel` at once with one torch thread
each. All overrides are composed and checked before the first training starts. The command resumes: a finished
training (final_metrics.json) is skipped, an interrupted one continues from its last checkpoint, so
re-running after Ctrl-C (or with train_only=true first) redoes nothing. The report is
outputs/reproduce/<study>/report.md.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path

import hydra
from hydra import compose
from hydra.core.config_store import ConfigStore
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from vessel_env.study.reproduction import ReproduceConfig, evaluate_study
from vessel_env.training.config import register_configs, to_config, updates_per_iteration

ROOT = Path(__file__).resolve().parents[1]
ConfigStore.instance().store(name="reproduce_schema", node=ReproduceConfig)
register_configs()
OVERRIDES_FILE = "reproduce_overrides.json"  # what a training was started with, to refuse mixing


def training_overrides(cfg: ReproduceConfig, name: str, seed: int) -> list[str]:
    """The training's own overrides (what makes it this training); threads and progress are added at launch."""
    return [*cfg.variants[name], *cfg.train_overrides, f"train.seed={seed}"]


def check_overrides(cfg: ReproduceConfig, runs: dict[tuple[str, int], Path]) -> dict[tuple[str, int], int]:
    """Compose and validate every training's config, so a bad override fails before any training;
    refuse a training directory that holds a run started with other overrides. Returns each
    training's DDPG updates (the bulk of its cost)."""
    updates = {}
    for (name, seed), run_dir in runs.items():
        overrides = training_overrides(cfg, name, seed)
        try:  # compose works inside this Hydra app: same conf/ directory
            train_cfg = to_config(compose(config_name="config", overrides=overrides))
        except Exception as err:
            raise SystemExit(f"variant {name!r}: {err}") from err
        updates[name, seed] = train_cfg.train.iterations * updates_per_iteration(train_cfg)
        recorded = run_dir / OVERRIDES_FILE
        if recorded.is_file() and json.loads(recorded.read_text()) != overrides:
            raise SystemExit(
                f"{run_dir} holds a training started with {json.loads(recorded.read_text())}, not {overrides}; "
                "pass another train_root (or delete that directory) to train these settings"
            )
    return updates


def run_training(overrides: list[str], run_dir: Path) -> str:
    """One training as a subprocess (skipped when finished, resumed when started); returns what it did."""
    if (run_dir / "final_metrics.json").is_file():
        return "done before"
    resume = (run_dir / "checkpoints" / "last.pt").is_file()
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / OVERRIDES_FILE).write_text(json.dumps(overrides))
    cmd = [
        sys.executable,
        str(ROOT / "pipelines" / "train.py"),
        *overrides,
        "train.num_threads=1",
        "train.progress=false",
        *([f"train.resume={run_dir}"] if resume else []),
        f"hydra.run.dir={run_dir}",
    ]
    t0 = time.perf_counter()
    with (run_dir / "train.log").open("a") as log:
        log.write(" ".join(cmd) + "\n")
        log.flush()
        done = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, cwd=ROOT, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"training {run_dir} failed (exit {done.returncode}); see {run_dir / 'train.log'}")
    final = json.loads((run_dir / "final_metrics.json").read_text())
    return (
        f"{'resumed, ' if resume else ''}{(time.perf_counter() - t0) / 60:.1f} min, final return {final['return']:.1f}"
    )


def train_all(cfg: ReproduceConfig, runs: dict[tuple[str, int], Path]) -> float:
    """Every training, `parallel` at a time; prints one line as each ends. Returns the wall time (s)."""
    t0 = time.perf_counter()
    todo = sum(not (d / "final_metrics.json").is_file() for d in runs.values())
    print(f"{len(runs)} trainings ({len(runs) - todo} finished before), {cfg.parallel} at a time", flush=True)
    with ThreadPoolExecutor(cfg.parallel) as pool:
        futures = {
            pool.submit(run_training, training_overrides(cfg, name, seed), run_dir): (name, seed)
            for (name, seed), run_dir in runs.items()
        }
        for i, future in enumerate(as_completed(futures), 1):
            name, seed = futures[future]
            minutes = (time.perf_counter() - t0) / 60
            print(f"[{i}/{len(runs)}, {minutes:.1f} min] {name} seed {seed}: {future.result()}", flush=True)
    return time.perf_counter() - t0


@hydra.main(config_path="../conf", config_name="reproduce", version_base="1.3")
def main(cfg_in: DictConfig) -> None:
    cfg: ReproduceConfig = OmegaConf.to_object(cfg_in)
    root = Path(cfg.train_root)
    # seed-major (the report's order; among trainings of equal cost also the schedule's)
    every_seed = sorted({s for name in cfg.variants for s in cfg.seeds_of(name)})
    runs = {
        (name, seed): root / name / f"seed_{seed}"
        for seed in every_seed
        for name in cfg.variants
        if seed in cfg.seeds_of(name)
    }
    updates = check_overrides(cfg, runs)
    # longest first (agent=paper's 80k updates against 20k): no long training runs alone at the end
    # while the other cores idle; the sort is stable, so equal trainings stay seed-major
    schedule = dict(sorted(runs.items(), key=lambda item: -updates[item[0]]))
    out = Path(HydraConfig.get().runtime.output_dir)
    t_train = train_all(cfg, schedule)
    if cfg.train_only:
        return
    report = evaluate_study(cfg, runs, out, training_times(cfg, runs, t_train))
    print(f"report: {report}")


def training_times(cfg: ReproduceConfig, runs: dict[tuple[str, int], Path], t_train: float) -> list[str]:
    """Wall time of each variant's trainings (from their final_metrics.json) and of this invocation."""
    lines = []
    for name in cfg.variants:
        walls = [
            json.loads((d / "final_metrics.json").read_text())["wall_time_s"]
            for (n, _), d in runs.items()
            if n == name and (d / "final_metrics.json").is_file()
        ]
        if walls:
            lines.append(
                f"training {name}: {len(walls)} seeds, {sum(walls) / len(walls) / 60:.1f} min each "
                f"({min(walls) / 60:.1f}-{max(walls) / 60:.1f}), {cfg.parallel} at a time on this machine"
            )
    total = sum(
        json.loads((d / "final_metrics.json").read_text())["wall_time_s"]
        for d in runs.values()
        if (d / "final_metrics.json").is_file()
    )
    lines.append(
        f"all trainings: {total / 60:.1f} min of training time, {total / 60 / cfg.parallel:.1f} min of wall "
        f"time at {cfg.parallel} at a time (this invocation trained for {t_train / 60:.1f} min)"
    )
    return lines


if __name__ == "__main__":
    main()
