"""Figures (PNG, matplotlib) and the markdown report of the paper's reproduction."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from tensordict import TensorDictBase

from vessel_env.reproduction import VARIANTS

METRIC_COLUMNS = (
    ("reward[boundary]", "R boundary"),
    ("reward[boundary + rudder penalty]", "R boundary+pen"),
    ("reward[gaussian]", "R gaussian"),
    ("reward[gaussian + rudder penalty]", "R gaussian+pen"),
    ("rms_y_e", "RMS y_e (m)"),
    ("steady_abs_y_e_leg", "steady |y_e| (m)"),
    ("rudder_total_variation", "rudder TV (deg)"),
    ("mean_abs_delta_dot", "mean |δ̇| (deg/s)"),
)


def _series(rollout: TensorDictBase) -> dict:
    data = rollout.detach().to("cpu")
    nxt = data["next"]
    return {
        "t": nxt["t"][0].double().numpy(),
        "north": nxt["ship", "x"][0].double().numpy(),
        "east": nxt["ship", "y"][0].double().numpy(),
        "y_e": nxt["y_e"][0].double().numpy(),
        "psi_tilde": nxt["psi_tilde"][0].double().numpy() * 180 / math.pi,
        # actual rudder in the command's sign (positive turns to starboard), deg
        "delta": -nxt["ship", "delta"][0].double().numpy() * 180 / math.pi,
        "delta_c": data["action"][0, :, 0].double().numpy() * 180 / math.pi,
        "waypoints": data["waypoints"][0, 0].double().numpy(),
    }


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_tracks(rollouts: dict[str, TensorDictBase], path: Path, title: str) -> Path:
    fig, ax = plt.subplots(figsize=(9, 7))
    first = _series(next(iter(rollouts.values())))
    wps = first["waypoints"]
    ax.plot(wps[:, 1], wps[:, 0], "k--", lw=1, label="path")
    ax.plot(wps[:, 1], wps[:, 0], "ko", ms=4)
    for name, rollout in rollouts.items():
        s = _series(rollout)
        ax.plot(s["east"], s["north"], lw=1.2, label=name)
    ax.set(xlabel="East (m)", ylabel="North (m)", title=title, aspect="equal")
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.02, 0.5))
    return _save(fig, path)


def plot_signals(
    rollouts: dict[str, TensorDictBase], path: Path, keys: tuple[str, ...], title: str, ylim: dict | None = None
) -> Path:
    labels = {"y_e": "y_e (m)", "psi_tilde": "ψ̃ (deg)", "delta": "δ (deg)", "delta_c": "δ_c (deg)"}
    fig, axes = plt.subplots(len(keys), 1, figsize=(8, 2.6 * len(keys)), sharex=True, squeeze=False)
    for name, rollout in rollouts.items():
        s = _series(rollout)
        for ax, key in zip(axes[:, 0], keys, strict=True):
            ax.plot(s["t"], s[key], lw=1, label=name)
    for ax, key in zip(axes[:, 0], keys, strict=True):
        ax.set_ylabel(labels[key])
        ax.grid(alpha=0.3)
        if ylim and key in ylim:
            ax.set_ylim(*ylim[key])
    axes[0, 0].set_title(title)
    axes[0, 0].legend(fontsize=7)
    axes[-1, 0].set_xlabel("time (s)")
    return _save(fig, path)


def plot_rudder_pair(without: TensorDictBase, with_: TensorDictBase, path: Path, names: tuple[str, str]) -> Path:
    fig, axes = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    for ax, rollout, name in zip(axes, (without, with_), names, strict=True):
        s = _series(rollout)
        ax.plot(s["t"], s["delta_c"], lw=0.8, label="δ_c (commanded)")
        ax.plot(s["t"], s["delta"], lw=1.2, label="δ (actual)")
        ax.set(ylabel="rudder (deg)", title=name)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[-1].set_xlabel("time (s)")
    return _save(fig, path)


def _fmt(value: float) -> str:
    return "nan" if value != value else f"{value:.1f}" if abs(value) >= 10 else f"{value:.2f}"


def metrics_table(results: dict[str, dict]) -> str:
    head = "| controller | " + " | ".join(label for _, label in METRIC_COLUMNS) + " |"
    rule = "|" + "---|" * (len(METRIC_COLUMNS) + 1)
    rows = [
        f"| {name} | " + " | ".join(_fmt(metrics[key]) for key, _ in METRIC_COLUMNS) + " |"
        for name, metrics in results.items()
    ]
    return "\n".join([head, rule, *rows])


def table1_markdown(rows: list[dict]) -> str:
    lines = ["| reward | DRL | LOS |", "|---|---|---|"]
    lines += [f"| {r['reward']} | {_fmt(r['DRL'])} | {_fmt(r['LOS'])} |" for r in rows]
    return "\n".join(lines)


def claims(results_a: dict, results_b: dict, drl: dict[str, str], names_b: dict[str, str]) -> list[dict]:
    """The paper's four claims checked against the measured numbers (holds: True/False/None)."""
    out = []
    r1 = [(v, results_a[drl[v]][f"reward[{v}]"], results_a["LOS"][f"reward[{v}]"]) for v in VARIANTS if v in drl]
    out.append(
        {
            "claim": "1. DRL's cumulative reward exceeds LOS's on scenario A for each reward variant",
            "holds": all(d > los for _, d, los in r1) if r1 else None,
            "numbers": "; ".join(f"{v}: DRL {_fmt(d)} vs LOS {_fmt(los)}" for v, d, los in r1),
        }
    )
    pairs = [(a, b) for a, b in (("boundary", "boundary + rudder penalty"), ("gaussian", "gaussian + rudder penalty"))]
    r2 = [
        (a, results_a[drl[a]]["rudder_total_variation"], results_a[drl[b]]["rudder_total_variation"])
        for a, b in pairs
        if a in drl and b in drl
    ]
    out.append(
        {
            "claim": "2. The rudder penalty lowers the rudder total variation (scenario A)",
            "holds": all(pen < plain for _, plain, pen in r2) if r2 else None,
            "numbers": "; ".join(f"{a}: {_fmt(p)} deg without, {_fmt(q)} deg with" for a, p, q in r2),
        }
    )
    if "boundary" in drl and "gaussian" in drl:
        b, g = (results_a[drl[v]]["steady_abs_y_e_leg"] for v in ("boundary", "gaussian"))
        out.append(
            {
                "claim": "3. Gaussian reward ends closer to the path than boundary reward (steady |y_e|, A)",
                "holds": None if math.isnan(g + b) else g < b,
                "numbers": f"gaussian {_fmt(g)} m, boundary {_fmt(b)} m",
            }
        )
    if {"drl", "drl_sse", "ilos"} <= names_b.keys():
        d, s, i = (results_b[names_b[k]]["steady_abs_y_e_leg"] for k in ("drl", "drl_sse", "ilos"))
        out.append(
            {
                "claim": "4. Under current DRL keeps an offset; with SSE its steady |y_e| < 1 m, comparable to ILOS",
                "holds": None if math.isnan(d + s) else d >= 1.0 and s < 1.0,
                "numbers": f"DRL {_fmt(d)} m, DRL + SSE {_fmt(s)} m, ILOS {_fmt(i)} m",
            }
        )
    return out


def write_report(
    path: Path,
    *,
    table1_rows: list[dict],
    results_a: dict,
    results_b: dict,
    claim_rows: list[dict],
    figures: dict[str, Path],
    settings: list[str],
    timings: list[str],
    duration_a: float = 1000.0,
) -> Path:
    verdict = {True: "holds", False: "does NOT hold", None: "not checked (a policy or a settled leg is missing)"}
    lines = [
        "# Reproduction of Martinsen & Lekkas (2018): straight-path following with DDPG",
        "",
        "All numbers below were measured by this run; nothing is copied from the paper.",
        "",
        "## Settings",
        *[f"- {s}" for s in settings],
        "",
        f"## Table 1: cumulative reward over {duration_a:.0f} s of scenario A",
        "",
        table1_markdown(table1_rows),
        "",
        "## The paper's claims, checked",
        "",
        *[f"- **{c['claim']}**: {verdict[c['holds']]} ({c['numbers']})" for c in claim_rows],
        "",
        "## Scenario A (multi-leg path, no current): every controller",
        "",
        metrics_table(results_a),
        "",
        "## Scenario B (0.9 m/s current towards 45 deg)",
        "",
        metrics_table(results_b),
        "",
        "R = cumulative reward under each reward function (the rudder penalty uses the settings' c);"
        " steady |y_e| = mean over the last 200 s of each leg followed for at least 200 s.",
        "",
        "## Figures",
        "",
        *[f"### {title}\n\n![{title}]({fig.name})\n" for title, fig in figures.items()],
        "## Wall time",
        *[f"- {t}" for t in timings],
        "",
    ]
    path.write_text("\n".join(lines))
    return path
