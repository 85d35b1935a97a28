"""Figures (PNG and PDF, matplotlib) and the markdown reports of the reproduction.

Every figure draws a controller in the same colour (`color`), DRL groups as their mean over seeds
with a 95 % bootstrap band, SSE-compensated controllers dashed. This module only draws and writes:
it takes rollouts, metric summaries and names from `vessel_env.study.reproduction` and imports nothing
from it.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from tensordict import TensorDictBase

from vessel_env.study.stats import RULE, band, fmt_ci

# one colour per controller across every figure (SSE variants: the same colour, dashed)
_FIXED = {
    "DRL (boundary)": "tab:blue",
    "DRL (boundary + rudder penalty)": "tab:cyan",
    "DRL (gaussian)": "tab:green",
    "DRL (gaussian + rudder penalty)": "tab:olive",
    "DRL (gaussian, random current)": "tab:purple",
    "DRL (boundary, agent=paper)": "tab:brown",
    "LOS, tuned": "tab:orange",
    "ILOS, tuned": "tab:pink",
    "LOS": "black",
    "LOS, SIMmariner loop": "dimgray",
    "LOS, 583 m": "darkgray",
    "ILOS": "tab:red",
    "ILOS, SIMmariner loop": "lightcoral",
}
_SPARE = ["gold", "navy", "teal", "maroon", "lime", "indigo"]
_assigned: dict[str, str] = {}


def color(name: str) -> str:
    base = name.removesuffix(" + SSE")
    if base in _FIXED:
        return _FIXED[base]
    if base not in _assigned:
        _assigned[base] = _SPARE[len(_assigned) % len(_SPARE)]
    return _assigned[base]


def _style(name: str) -> dict:
    return {"color": color(name), "ls": "--" if name.endswith(" + SSE") else "-"}


def _np(x) -> np.ndarray:
    return x.detach().to("cpu").double().numpy()


def _series(rollout: TensorDictBase) -> dict:
    """(B, T) arrays of a rollout (one row per seed), angles in deg."""
    nxt = rollout["next"]
    return {
        "t": _np(nxt["t"][0]),
        "north": _np(nxt["ship", "x"]),
        "east": _np(nxt["ship", "y"]),
        "y_e": _np(nxt["y_e"]),
        "psi_tilde": np.degrees(_np(nxt["psi_tilde"])),
        "delta": -np.degrees(_np(nxt["ship", "delta"])),  # actual rudder, in the command's sign
        "delta_c": np.degrees(_np(rollout["action"][..., 0])),
        "wp_index": nxt["wp_index"].to("cpu").numpy(),
        "waypoints": _np(rollout["waypoints"][0, 0]),
    }


def _save(fig, path: Path) -> Path:
    """`path` without suffix: writes path.png and path.pdf, returns the PNG."""
    fig.tight_layout()
    png = path.with_suffix(".png")
    fig.savefig(png, dpi=110)
    fig.savefig(path.with_suffix(".pdf"))
    plt.close(fig)
    return png


def _banded(ax, t: np.ndarray, rows: np.ndarray, name: str, lw: float = 1.2, alpha: float = 1.0) -> None:
    mean, lo, hi = band(rows)
    n = rows.shape[0]
    ax.plot(t, mean, lw=lw, alpha=alpha, label=name + (f" (mean of {n} seeds)" if n > 1 else ""), **_style(name))
    if n > 1:
        ax.fill_between(t, lo, hi, color=color(name), alpha=0.18 * alpha, lw=0)


LABELS = {"y_e": "y_e (m)", "psi_tilde": "ψ̃ (deg)", "delta": "δ (deg)", "delta_c": "δ_c (deg)"}


def plot_signals(
    rollouts: dict[str, TensorDictBase],
    path: Path,
    keys: tuple[str, ...],
    title: str,
    ylim: dict | None = None,
    secondary: tuple[str, ...] = (),
) -> Path:
    """Signals against time, each controller's mean over seeds with its band; `secondary` drawn thin."""
    fig, axes = plt.subplots(len(keys), 1, figsize=(9, 2.8 * len(keys)), sharex=True, squeeze=False)
    for name, rollout in rollouts.items():
        s = _series(rollout)
        thin = name in secondary
        for ax, key in zip(axes[:, 0], keys, strict=True):
            _banded(ax, s["t"], s[key], name, lw=0.8 if thin else 1.3, alpha=0.6 if thin else 1.0)
    for ax, key in zip(axes[:, 0], keys, strict=True):
        ax.set_ylabel(LABELS[key])
        ax.grid(alpha=0.3)
        if ylim and key in ylim:
            ax.set_ylim(*ylim[key])
    axes[0, 0].set_title(title)
    axes[0, 0].legend(fontsize=7, loc="upper right")
    axes[-1, 0].set_xlabel("time (s)")
    return _save(fig, path)


def _along_track(s: dict, i: int, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Ship i's along-track distance (km) and cross-track error (m) while on leg k."""
    on = s["wp_index"][i] == k
    p0, p1 = s["waypoints"][k], s["waypoints"][k + 1]
    unit = (p1 - p0) / np.linalg.norm(p1 - p0)
    along = (s["north"][i][on] - p0[0]) * unit[0] + (s["east"][i][on] - p0[1]) * unit[1]
    return along / 1000.0, s["y_e"][i][on]


def plot_tracks(rollouts: dict[str, TensorDictBase], path: Path, title: str) -> Path:
    """Fig. 5: the map (North to the right, every seed's track), and per leg the cross-track error
    against the along-track distance, where the controllers differ (legs no ship reached are left out)."""
    series = {name: _series(r) for name, r in rollouts.items()}
    wps = next(iter(series.values()))["waypoints"]
    legs = [k for k in range(len(wps) - 1) if any((s["wp_index"] == k).any() for s in series.values())]
    fig = plt.figure(figsize=(12, 7.5))
    grid = fig.add_gridspec(2, len(legs), height_ratios=[0.8, 1])
    ax = fig.add_subplot(grid[0, :])
    ax.plot(wps[:, 0] / 1000, wps[:, 1] / 1000, "k--", lw=1, label="path")
    ax.plot(wps[:, 0] / 1000, wps[:, 1] / 1000, "ko", ms=4)
    for name, s in series.items():
        for i in range(s["north"].shape[0]):
            label = name if i == 0 else None
            ax.plot(s["north"][i] / 1000, s["east"][i] / 1000, lw=1.0, alpha=0.7, label=label, **_style(name))
    ax.set(xlabel="North (km)", ylabel="East (km)", title=f"{title}: tracks (every seed)", aspect="equal")
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    for j, k in enumerate(legs):
        leg_ax = fig.add_subplot(grid[1, j])
        for name, s in series.items():
            for i in range(s["north"].shape[0]):
                along, y_e = _along_track(s, i, k)
                leg_ax.plot(along, y_e, lw=0.9, alpha=0.7, **_style(name))
        leg_ax.axhline(0, color="k", lw=0.6, ls="--")
        leg_ax.set(title=f"leg {k + 1}", xlabel="along-track (km)")
        leg_ax.set_ylim(-40, 110 if k == 0 else 40)
        leg_ax.grid(alpha=0.3)
        if j == 0:
            leg_ax.set_ylabel("cross-track y_e (m)")
    return _save(fig, path)


def median_row(rollout: TensorDictBase, term: str = "boundary") -> int:
    """The ship (seed) whose cumulative `term` reward is the median of the rollout's ships."""
    returns = rollout["next", "reward_terms", term].sum(-1)
    return int(returns.argsort()[(returns.numel() - 1) // 2])


def plot_rudder_pair(without: TensorDictBase, with_: TensorDictBase, path: Path, names: tuple[str, str]) -> Path:
    """Figs. 7-8: commanded and actual rudder without and with the penalty, each group's median-return
    seed (seed 0 may be one that failed)."""
    fig, axes = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    for ax, rollout, name in zip(axes, (without, with_), names, strict=True):
        s, i = _series(rollout), median_row(rollout)
        ax.plot(s["t"], s["delta_c"][i], lw=0.7, color="0.55", label="δ_c (commanded)")
        ax.plot(s["t"], s["delta"][i], lw=1.3, color=color(name), label="δ (actual)")
        ax.set(ylabel="rudder (deg)", title=f"{name}, the seed of median return (ship {i} of {s['delta'].shape[0]})")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    axes[-1].set_xlabel("time (s)")
    return _save(fig, path)


def main_figures(rollouts: dict, names: dict[str, str], out: Path) -> dict[str, Path]:
    """The paper's figures from the scenario rollouts; `names` maps roles to controller names."""
    a, b = rollouts["A"], rollouts["B"]
    drl = [names[v] for v in ("boundary", "gaussian", "paper_ddpg") if v in names]
    figs = {}
    shown = {name: a[name] for name in [*drl, "LOS, tuned", "LOS"] if name in a}
    figs["Fig. 5: scenario A, tracks and cross-track error per leg"] = plot_tracks(
        shown, out / "fig5_tracks", "scenario A"
    )
    figs["Fig. 6: scenario A, cross-track error"] = plot_signals(
        shown, out / "fig6_cross_track", ("y_e",), "scenario A: cross-track error"
    )
    for tracking in ("boundary", "gaussian"):
        pen = f"{tracking} + rudder penalty"
        if tracking in names and pen in names:
            figs[f"Figs. 7-8: rudder without / with the penalty ({tracking} reward)"] = plot_rudder_pair(
                a[names[tracking]], a[names[pen]], out / f"fig7_8_rudder_{tracking}", (names[tracking], names[pen])
            )
    conv = {names[v]: a[names[v]] for v in ("boundary", "gaussian") if v in names}
    if "gaussian" in names and f"{names['gaussian']} + SSE" in a:
        conv[f"{names['gaussian']} + SSE"] = a[f"{names['gaussian']} + SSE"]
    if conv:
        figs["Fig. 9: convergence of y_e (scenario A), with and without SSE"] = plot_signals(
            conv, out / "fig9_convergence", ("y_e",), "scenario A: y_e convergence", ylim={"y_e": (-25, 25)}
        )
    current = names.get("gaussian, random current")
    plain = names.get("gaussian")
    shown_b, secondary = {}, ()
    if current is not None:
        shown_b |= {current: b[current], f"{current} + SSE": b[f"{current} + SSE"]}
    if plain is not None:  # the policy trained without current, as a secondary line
        shown_b |= {plain: b[plain], f"{plain} + SSE": b[f"{plain} + SSE"]}
        secondary = (plain, f"{plain} + SSE")
    shown_b |= {name: b[name] for name in ("ILOS, tuned", "ILOS", "LOS") if name in b}
    figs["Figs. 10-11: under current (scenario B)"] = plot_signals(
        shown_b,
        out / "fig10_11_current",
        ("y_e", "psi_tilde"),
        "scenario B: 0.9 m/s current towards 45 deg",
        ylim={"y_e": (-30, 105)},
        secondary=secondary,
    )
    return figs


METRIC_COLUMNS = (
    ("reward[boundary]", "R boundary"),
    ("reward[boundary + rudder penalty]", "R boundary+pen"),
    ("reward[gaussian]", "R gaussian"),
    ("reward[gaussian + rudder penalty]", "R gaussian+pen"),
    ("rms_y_e", "RMS y_e (m)"),
    ("steady_abs_y_e", "steady |y_e| (m)"),
    ("rudder_tv", "rudder TV (deg)"),
    ("rudder_tv_settled", "rudder TV settled (deg)"),
    ("rms_delta_dot_settled", "RMS δ̇ settled (deg/s)"),
)


def metrics_table(results: dict[str, dict], columns=METRIC_COLUMNS) -> str:
    head = "| controller | " + " | ".join(label for _, label in columns) + " |"
    rule = "|" + "---|" * (len(columns) + 1)
    rows = [
        f"| {name} | " + " | ".join(fmt_ci(metrics[key]) for key, _ in columns) + " |"
        for name, metrics in results.items()
    ]
    return "\n".join([head, rule, *rows])


def steady_legs_table(results: dict[str, dict]) -> str:
    legs = max(len(m["steady_abs_y_e_legs"]) for m in results.values())
    head = "| controller | " + " | ".join(f"leg {k + 1}" for k in range(legs)) + " |"
    rule = "|" + "---|" * (legs + 1)
    rows = [
        f"| {name} | " + " | ".join(fmt_ci(leg) for leg in m["steady_abs_y_e_legs"]) + " |"
        for name, m in results.items()
    ]
    return "\n".join([head, rule, *rows])


def table1_markdown(rows: list[dict]) -> str:
    """Table 1: DRL and each LOS, the ratio DRL/LOS for the tuned and the paper-described LOS, and the
    paper's own values (labelled as the paper's) beside them."""
    skip = ("reward", "controller", "DRL", "ratio", "paper")
    los = [k for k in rows[0] if k not in skip] if rows else []
    ratios = [k for k in ("LOS, tuned", "LOS") if any(k in r.get("ratio", {}) for r in rows)]
    head = ["reward", "DRL (mean [95 % CI])", *los, *[f"DRL/{k}" for k in ratios]]
    head += ["the paper: DRL", "the paper: LOS", "the paper: DRL/LOS"]
    lines = ["| " + " | ".join(head) + " |", "|---" * len(head) + "|"]
    for r in rows:
        cells = [r["reward"], fmt_ci(r["DRL"]), *[fmt_ci(r[k]) for k in los]]
        cells += [f"{r['ratio'][k]:.2f}" if k in r.get("ratio", {}) else "—" for k in ratios]
        p = r.get("paper")
        cells += [f"{p['DRL']:g}", f"{p['LOS']:g}", f"{p['ratio']:.2f}"] if p else ["—", "—", "—"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _claim_line(c: dict) -> str:
    parts = "; ".join(f"{p['what']}: {p['verdict']} ({fmt_ci(p['x'])} vs {fmt_ci(p['y'])})" for p in c["parts"])
    extra = f"; ILOS {fmt_ci(c['ilos'])} m" if "ilos" in c else ""
    extra += f"; ILOS, tuned {fmt_ci(c['ilos_tuned'])} m" if "ilos_tuned" in c else ""
    if "paper" in c:
        extra += "; the paper's values (DRL vs LOS): " + ", ".join(
            f"{v} {p['DRL']:g} vs {p['LOS']:g} ({p['ratio']:.2f})" for v, p in c["paper"].items()
        )
    return f"- **{c['claim']}**: **{c['verdict']}** — {parts}{extra}"


def _moved_lines(first: dict | None, claims: list[dict]) -> list[str]:
    """A table of each claim's (and part's) verdict on the first seeds alone and on every seed."""
    if not first:
        return []
    before = {c["claim"]: c for c in first["claims"]}
    lines = [
        f"### Verdicts on seeds {first['seeds']} alone and on every seed",
        "",
        "Variants whose five seeds left a claim undecided were trained on more seeds; the same rule on the "
        "first seeds alone gives the left column.",
        "",
        f"| claim or part | seeds {first['seeds'][0]}-{first['seeds'][-1]} | every seed | moved |",
        "|---|---|---|---|",
    ]
    for c in claims:
        old = before.get(c["claim"])
        if old is None:
            continue
        lines.append(f"| **{_cell(c['claim'])}** | {old['verdict']} | {c['verdict']} | {_moved(old, c)} |")
        old_parts = {p["what"]: p for p in old["parts"]}
        for p in c["parts"]:
            q = old_parts.get(p["what"])
            if q is not None:
                n_old, n_new = q["x"].get("n"), p["x"].get("n")
                lines.append(
                    f"| {_cell(p['what'])} (n = {n_old} → {n_new}) | {q['verdict']} | {p['verdict']} | {_moved(q, p)} |"
                )
    return [*lines, ""]


def _cell(text: str) -> str:
    """Text for a markdown table cell: its pipes (|y_e|) escaped."""
    return text.replace("|", "\\|")


def _moved(old: dict, new: dict) -> str:
    return "**yes**" if old["verdict"] != new["verdict"] else "no"


def write_main_report(path: Path, *, result: dict, settings: list[str], timings: list[str], duration_a: float) -> Path:
    results_a, results_b = result["results"]["A"], result["results"]["B"]
    lines = [
        "# Reproduction of Martinsen & Lekkas (2018): straight-path following with DDPG",
        "",
        "All numbers below were measured by this run; nothing is copied from the paper. DRL numbers are the "
        "mean over training seeds with a 95 % bootstrap interval in brackets; LOS and ILOS are deterministic.",
        "",
        "## Settings",
        *[f"- {s}" for s in settings],
        "",
        f"## Table 1: cumulative reward over {duration_a:.0f} s of scenario A",
        "",
        table1_markdown(result["table1"]),
        "",
        "## The paper's claims, checked",
        "",
        f"Rule: {RULE}.",
        "",
        *[_claim_line(c) for c in result["claims"]],
        "",
        *_moved_lines(result.get("claims_first_seeds"), result["claims"]),
        "## Scenario A (multi-leg path, no current): every controller",
        "",
        metrics_table(results_a),
        "",
        "Steady |y_e| per leg (settled window of each leg):",
        "",
        steady_legs_table(results_a),
        "",
        "## Scenario B (0.9 m/s current towards 45 deg)",
        "",
        metrics_table(results_b),
        "",
        "R = cumulative reward under each reward function (the rudder penalty uses the settings' c); rudder TV = "
        "total variation of the actual rudder angle; 'settled' = without the first 150 s after the start and "
        "after each waypoint switch.",
        "",
        "## Figures",
        "",
        "PDF versions beside each PNG.",
        "",
        *[f"### {title}\n\n![{title}]({fig.name})\n" for title, fig in result["figures"].items()],
        "## Wall time",
        *[f"- {t}" for t in timings],
        "",
    ]
    path.write_text("\n".join(lines))
    return path


# --- study=rudder ----------------------------------------------------------------------------
_C_COLORS = {0.0: "tab:blue", 0.003: "tab:green", 0.01: "tab:orange", 0.03: "tab:red"}


_OBSERVATION_MARKERS = {"eq10": "o", "rudder": "s", "command": "^"}


def plot_pareto(per_ship: dict, settings: dict, results: dict, path: Path) -> Path:
    """Settled rudder activity against tracking return: a dot per seed, mean and CI cross per setting."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 5), sharey=True)
    for ax, x_key, x_label in (
        (axes[0], "rudder_tv_settled", "actual rudder total variation on settled windows (deg)"),
        (axes[1], "rms_delta_dot_settled", "RMS actual rudder rate on settled windows (deg/s)"),
    ):
        for name, st in settings.items():
            c = _C_COLORS.get(st["c"], "tab:gray")
            marker = _OBSERVATION_MARKERS.get(st.get("observation", "rudder" if st["observed"] else "eq10"), "o")
            face = c if st["pretanh"] else "none"
            xs, ys = per_ship[name][x_key], per_ship[name]["return_boundary"]
            ax.scatter(xs, ys, marker=marker, facecolors=face, edgecolors=c, s=22, alpha=0.6)
            mx, my = results[name][x_key], results[name]["return_boundary"]
            ax.errorbar(
                mx["mean"],
                my["mean"],
                xerr=[[mx["mean"] - mx["lo"]], [mx["hi"] - mx["mean"]]],
                yerr=[[my["mean"] - my["lo"]], [my["hi"] - my["mean"]]],
                fmt=marker,
                color=c,
                mfc=face,
                ms=9,
                capsize=3,
                label=name,
            )
        if "LOS" in per_ship:
            ax.scatter(per_ship["LOS"][x_key], per_ship["LOS"]["return_boundary"], marker="*", s=120, c="k")
            ax.annotate("LOS", (per_ship["LOS"][x_key][0], per_ship["LOS"]["return_boundary"][0]), fontsize=8)
        ax.set(xlabel=x_label)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("tracking return, boundary reward (scenario A)")
    axes[1].legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.suptitle(
        "claim 2: colour = c; circle = eq. 10, square = rudder observed, triangle = penalty on the command with the "
        "previous command observed; hollow = no pre-tanh penalty; cross = mean, 95 % CI",
        fontsize=9,
    )
    return _save(fig, path)


def plot_rudder_settings(rollouts: dict, settings: dict, path: Path) -> Path:
    """Seed 0's commanded and actual rudder for c = 0 and the largest c, rudder observed or not."""
    c_max = max(st["c"] for st in settings.values())
    chosen = [n for n, st in settings.items() if st["pretanh"] and st["c"] in (0.0, c_max)]
    order = {"eq10": 0, "rudder": 1, "command": 2}
    chosen.sort(key=lambda n: (order.get(settings[n].get("observation"), 0), settings[n]["c"]))
    fig, axes = plt.subplots(len(chosen), 1, figsize=(9, 2.3 * len(chosen)), sharex=True, squeeze=False)
    for ax, name in zip(axes[:, 0], chosen, strict=True):
        s = _series(rollouts[name])
        ax.plot(s["t"], s["delta_c"][0], lw=0.7, color="0.55", label="δ_c (commanded)")
        ax.plot(s["t"], s["delta"][0], lw=1.2, color=_C_COLORS.get(settings[name]["c"], "k"), label="δ (actual)")
        ax.set(ylabel="rudder (deg)", title=f"{name}, seed 0")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    axes[-1, 0].set_xlabel("time (s), scenario A")
    return _save(fig, path)


def write_rudder_report(path: Path, result: dict, settings: list[str], columns: tuple) -> Path:
    claim = result["claim"]
    holds = claim["holds_for"]
    parts = [
        f"| {p['what']} | {p['verdict']} | {fmt_ci(p['x'])} | {fmt_ci(p['y'])} | {fmt_ci(p['tracking_return'])} | "
        f"{fmt_ci(p['reference_tracking_return'])} |"
        for p in claim["parts"]
    ]
    lines = [
        "# Claim 2: does the rudder-rate penalty make the rudder smoother?",
        "",
        "All numbers below were measured by this run (study=rudder of pipelines/reproduce.py). Mean over training "
        "seeds, 95 % bootstrap interval in brackets. Boundary reward; the penalty -c * delta_dot^2 with delta_dot in "
        "deg/s acts on the actual rudder angle; 'rudder observed' adds that angle to the observation "
        "(env.observe_rudder); 'on the command' penalises the commanded rudder's change between control steps "
        "(reward.rudder_rate_on=command) and adds the previous command to the observation "
        "(env.observe_previous_action); exploration annealed to its end value within each run.",
        "",
        "## Settings",
        *[f"- {s}" for s in settings],
        "",
        "## Verdict",
        "",
        f"Rule: {RULE}.",
        "",
        f"Claim 2 overall: **{claim['verdict']}**. It holds for: "
        + ("; ".join(holds) if holds else "no setting")
        + ".",
        "",
        "| comparison | verdict | settled TV (deg) | reference's (deg) | tracking return | reference's |",
        "|---|---|---|---|---|---|",
        *parts,
        "",
        "## Every setting on scenario A",
        "",
        metrics_table(result["results"], columns),
        "",
        "## Figures",
        "",
        *[f"### {title}\n\n![{title}]({fig.name})\n" for title, fig in result["figures"].items()],
        "## Wall time",
        f"- evaluation: {result['eval_wall_time_s']:.0f} s",
        "",
    ]
    path.write_text("\n".join(lines))
    return path


def plot_disturbances(results: dict, wind_axis: dict, wave_axis: dict, path: Path) -> Path:
    """study=disturbances: return against the mean wind speed and against Hs, a row per cell, a line per
    controller (DRL: the mean over seeds with its 95 % band)."""
    cells = list(results)
    fig, axes = plt.subplots(len(cells), 2, figsize=(11, 3.2 * len(cells)), squeeze=False)
    for row, cell in zip(axes, cells, strict=True):
        for ax, axis, xlabel in ((row[0], wind_axis, "mean wind speed (m/s)"), (row[1], wave_axis, "Hs (m)")):
            names, x = list(axis), np.array(list(axis.values()))
            for name, by_condition in results[cell]["controllers"].items():
                if not all(c in by_condition for c in names):
                    continue
                per_seed = np.array([[v["return"] for v in by_condition[c]["per_seed"]] for c in names]).T
                mean, lo, hi = band(per_seed)
                ax.plot(x, mean, marker="o", label=name, **_style(name))
                if per_seed.shape[0] > 1:
                    ax.fill_between(x, lo, hi, color=color(name), alpha=0.18, lw=0)
            ax.set_xlabel(xlabel)
            ax.set_ylabel("return")
            ax.set_title(cell)
            ax.grid(alpha=0.3)
        row[1].legend(fontsize=7, loc="lower left")
    return _save(fig, path)


def _seeds_above_table(result: dict, conditions: list[str]) -> list[str]:
    """Per DRL row and condition: its seeds ending above the ILOS tuned in its training's conditions, and
    above the strongest tuned guidance of that condition (named)."""
    from vessel_env.study.robustness import ilos_bar, seeds_above, strongest_guidance

    drl = [n for n, row in result.get("rows", {}).items() if row["kind"] == "drl"]
    if not drl:
        return []
    lines = ["### seeds ending above the bar", "", "| controller | against | " + " | ".join(conditions) + " |"]
    lines.append("|---|---|" + "---:|" * len(conditions))
    for name in drl:
        bar = ilos_bar(result, name)
        if bar is not None:
            counts = [seeds_above(result, name, bar, c) for c in conditions]
            cells = [f"{k} of {n}" if k is not None else "—" for k, n in (c or (None, None) for c in counts)]
            lines.append(f"| {name} | {bar} | " + " | ".join(cells) + " |")
        cells = []
        for c in conditions:
            strongest = strongest_guidance(result, c)
            count = seeds_above(result, name, strongest, c) if strongest else None
            cells.append(f"{count[0]} of {count[1]} ({strongest})" if count else "—")
        lines.append(f"| {name} | the strongest tuned guidance | " + " | ".join(cells) + " |")
    return [*lines, ""]


def write_disturbance_report(
    path: Path,
    results: dict,
    cfg,
    conditions: list[str],
    metrics: dict[str, str],
    figure: Path,
    merged: tuple[str, ...] = (),
) -> Path:
    """study=disturbances: per cell and metric a table of controllers x conditions, the ships the DRL lost
    that the tuned ILOS of its training's conditions kept, and the figure. `merged`: the cells read back
    from an earlier run's metrics.json (disturbances.merge), which the report names."""
    measured = (
        f"The cells {', '.join(merged)} were measured by an earlier run (its metrics.json, {cfg.merge}), the others "
        "by this one"
        if merged
        else "All numbers below were measured by this run"
    )
    lines = [
        "# Every controller under wind, waves and a drifting current",
        "",
        f"{measured} (study=disturbances of pipelines/reproduce.py). "
        f"{cfg.num_envs} ships per cell and condition, starts of the cell's task drawn with seed {cfg.seed} (the "
        "training evaluation's), each ship with its own draw of the condition's disturbances; boundary reward. "
        "DRL rows: mean over training seeds, 95 % bootstrap interval in brackets; guidance rows: one controller.",
        "",
        f"![Return against wind speed and wave height]({figure.name})",
        "",
    ]
    for cell, result in results.items():
        lines += [f"## {cell}", ""]
        for key, label in metrics.items():
            lines += [f"### {label}", "", "| controller | " + " | ".join(conditions) + " |"]
            lines.append("|---|" + "---:|" * len(conditions))
            for name, by_condition in result["controllers"].items():
                cells = [fmt_ci(by_condition[c][key]) if c in by_condition else "—" for c in conditions]
                lines.append(f"| {name} | " + " | ".join(cells) + " |")
            lines.append("")
        lines += _seeds_above_table(result, conditions)
        lost = result["lost_ilos_kept"]
        if lost:
            lines += ["### ships lost that the tuned ILOS kept (per seed)", ""]
            lines += ["| controller | against | " + " | ".join(conditions) + " |"]
            lines.append("|---|---|" + "---:|" * len(conditions))
            for name, by_condition in lost.items():
                bar = next(iter(by_condition.values()))["ilos"]
                cells = [
                    ", ".join(map(str, by_condition[c]["per_seed"])) if c in by_condition else "—" for c in conditions
                ]
                lines.append(f"| {name} | {bar} | " + " | ".join(cells) + " |")
            lines.append("")
    path.write_text("\n".join(lines))
    return path
