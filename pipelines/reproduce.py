"""The whole reproduction in one command: train the five policies, evaluate, write the report.

python pipelines/reproduce.py                       # ~1 h on a 2-core CPU
python pipelines/reproduce.py parallel=1 'train_overrides=[train.iterations=10]'

Every training is `pipelines/train.py` with the variant's overrides (see conf/reproduce.yaml and
vessel_env/reproduction.py: ReproduceConfig), run as a subprocess into <out>/train/<variant>;
`parallel` of them at once, each with cpu_count // parallel threads. All overrides are composed
and checked before the first training starts. The report is <out>/report.md.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import hydra
from hydra import compose
from hydra.core.config_store import ConfigStore
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from vessel_env.reproduction import ReproduceConfig, evaluate_runs, write_report_for
from vessel_env.training.config import register_configs, to_config

ROOT = Path(__file__).resolve().parents[1]
ConfigStore.instance().store(name="reproduce_schema", node=ReproduceConfig)
register_configs()


def training_overrides(cfg: ReproduceConfig, name: str, threads: int) -> list[str]:
    return [
        *cfg.variants[name],
        *cfg.train_overrides,
        f"train.num_threads={threads}",
        "train.progress=false",
    ]


def check_overrides(cfg: ReproduceConfig) -> None:
    """Compose and validate every training's config, so a bad override fails before any training.

    Also checks that the penalised variants train with the rudder penalty they are scored with.
    """
    for name in cfg.variants:
        try:  # compose works inside this Hydra app: same conf/ directory
            train_cfg = to_config(compose(config_name="config", overrides=training_overrides(cfg, name, 1)))
        except Exception as err:
            raise SystemExit(f"variant {name!r}: {err}") from err
        c = train_cfg.reward.c_delta_dot
        if c > 0 and c != cfg.evaluate.rudder_penalty:
            raise SystemExit(
                f"variant {name!r}: reward.c_delta_dot={c} but evaluate.rudder_penalty={cfg.evaluate.rudder_penalty}; "
                "Table 1 scores each variant with the penalty it was trained with"
            )


def run_training(name: str, overrides: list[str], run_dir: Path) -> float:
    run_dir.mkdir(parents=True, exist_ok=True)
    cmd = [sys.executable, str(ROOT / "pipelines" / "train.py"), *overrides, f"hydra.run.dir={run_dir}"]
    t0 = time.perf_counter()
    with (run_dir / "train.log").open("w") as log:
        log.write(" ".join(cmd) + "\n")
        log.flush()
        done = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, cwd=ROOT, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"training {name!r} failed (exit {done.returncode}); see {run_dir / 'train.log'}")
    return time.perf_counter() - t0


@hydra.main(config_path="../conf", config_name="reproduce", version_base="1.3")
def main(cfg_in: DictConfig) -> None:
    cfg: ReproduceConfig = OmegaConf.to_object(cfg_in)
    check_overrides(cfg)
    out = Path(HydraConfig.get().runtime.output_dir)
    t0 = time.perf_counter()
    threads = max(1, (os.cpu_count() or 1) // cfg.parallel)
    runs = {name: out / "train" / name for name in cfg.variants}
    with ThreadPoolExecutor(cfg.parallel) as pool:
        futures = {
            name: pool.submit(run_training, name, training_overrides(cfg, name, threads), run_dir)
            for name, run_dir in runs.items()
        }
        walls = {name: f.result() for name, f in futures.items()}
    t_train = time.perf_counter() - t0
    evaluation = cfg.evaluate
    evaluation.runs = [str(r) for r in runs.values()]
    result = evaluate_runs(evaluation, out)
    timings = [f"training {name}: {wall / 60:.1f} min" for name, wall in walls.items()]
    timings.append(f"all trainings ({cfg.parallel} at a time, {threads} threads each): {t_train / 60:.1f} min")
    timings.append(f"total (trainings + evaluation): {(time.perf_counter() - t0) / 60:.1f} min")
    report = write_report_for(evaluation, result, out, timings)
    print(f"report: {report}")
    for line in timings:
        print(line)


if __name__ == "__main__":
    main()
