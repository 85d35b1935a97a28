"""The paper's Table 1 and its claims, decided from the evaluation's per-seed results by `stats.RULE`."""

from __future__ import annotations

from vessel_env.study.scenarios import LOS_LOOKAHEAD_PRINTED, VARIANTS
from vessel_env.study.stats import combine, compare, mean_ci

TUNED_LOS = "LOS, tuned"  # the bar claim 1 is decided against (docs/baselines.md)
LOS_COLUMNS = (TUNED_LOS, "LOS", "LOS, SIMmariner loop", f"LOS, {LOS_LOOKAHEAD_PRINTED:.0f} m")

# Martinsen & Lekkas (2018), Table 1: cumulative reward over scenario A, (DRL, LOS), as printed
PAPER_TABLE1 = {
    "boundary": (622.0, 598.0),
    "boundary + rudder penalty": (619.64, 596.44),
    "gaussian": (666.37, 592.54),
    "gaussian + rudder penalty": (626.15, 590.99),
}


def table1(results_a: dict[str, dict], names: dict[str, str]) -> list[dict]:
    """Table 1 rows: reward variant, DRL's cumulative reward (mean, interval) and each LOS variant's.

    `names` maps roles (VARIANTS keys, "paper_ddpg") to controller names; the paper's DDPG is scored
    with the boundary reward it was trained on.
    """
    rows = []
    for variant in VARIANTS:
        if variant in names:
            rows.append(_table1_row(variant, names[variant], results_a, variant))
    if "paper_ddpg" in names:
        rows.append(_table1_row("boundary, paper's DDPG (agent=paper)", names["paper_ddpg"], results_a, "boundary"))
    return rows


def _table1_row(label: str, controller: str, results_a: dict, variant: str) -> dict:
    key = f"reward[{variant}]"
    row = {"reward": label, "controller": controller, "DRL": results_a[controller][key]}
    row |= {los: results_a[los][key] for los in LOS_COLUMNS if los in results_a}
    drl = row["DRL"]["mean"]
    row["ratio"] = {los: drl / row[los]["mean"] for los in LOS_COLUMNS if los in row and row[los]["mean"] > 0}
    if label in PAPER_TABLE1:
        paper_drl, paper_los = PAPER_TABLE1[label]
        row["paper"] = {"DRL": paper_drl, "LOS": paper_los, "ratio": paper_drl / paper_los}
    return row


def claims(results: dict, names: dict[str, str]) -> list[dict]:
    """The paper's claims, each decided by `vessel_env.study.stats.RULE` over seeds.

    Each entry: claim, verdict, parts (each: what is compared, its verdict, both sides' intervals
    and per-seed values).
    """
    a, b = results["A"], results["B"]
    out = []

    def part(what: str, x: dict, y: dict, direction: str) -> dict:
        return {"what": what, "verdict": compare(x, y, direction), "x": x, "y": y}

    def claim(text: str, parts: list[dict]) -> None:
        out.append({"claim": text, "verdict": combine([p["verdict"] for p in parts]), "parts": parts})

    for los, text in ((TUNED_LOS, "the tuned LOS's"), ("LOS", "the paper's LOS's (3 ship lengths)")):
        if los not in a:
            continue
        claim(
            f"1{'' if los == TUNED_LOS else 'b'}. DRL's cumulative reward on scenario A exceeds {text}, "
            "for each reward variant",
            [
                part(f"{v}: DRL above {los}", a[names[v]][f"reward[{v}]"], a[los][f"reward[{v}]"], "above")
                for v in VARIANTS
                if v in names
            ],
        )
        out[-1]["paper"] = {v: {"DRL": d, "LOS": lo, "ratio": d / lo} for v, (d, lo) in PAPER_TABLE1.items()}
    pairs = (("boundary", "boundary + rudder penalty"), ("gaussian", "gaussian + rudder penalty"))
    claim(
        "2. The rudder-rate penalty lowers the rudder's total variation (scenario A, settled windows; "
        "the sweep of study=rudder answers this claim)",
        [
            part(
                f"{plain}: with the penalty below without",
                a[names[pen]]["rudder_tv_settled"],
                a[names[plain]]["rudder_tv_settled"],
                "below",
            )
            for plain, pen in pairs
            if plain in names and pen in names
        ],
    )
    if "boundary" in names and "gaussian" in names:
        claim(
            "3. The Gaussian reward ends closer to the path than the boundary reward (steady |y_e|, scenario A)",
            [
                part(
                    "gaussian below boundary",
                    a[names["gaussian"]]["steady_abs_y_e"],
                    a[names["boundary"]]["steady_abs_y_e"],
                    "below",
                )
            ],
        )
    current = names.get("gaussian, random current")
    if current is not None:
        one_metre = mean_ci([1.0])
        drl, sse = b[current]["steady_abs_y_e"], b[f"{current} + SSE"]["steady_abs_y_e"]
        claim(
            "4. Under current (scenario B) the current-trained DRL keeps an offset, and with SSE its steady |y_e| "
            "is below 1 m, comparable to ILOS",
            [
                part("DRL without SSE above DRL with SSE", drl, sse, "above"),
                part("DRL with SSE below 1 m", sse, one_metre, "below"),
            ],
        )
        out[-1]["ilos"] = b["ILOS"]["steady_abs_y_e"]
        if "ILOS, tuned" in b:
            out[-1]["ilos_tuned"] = b["ILOS, tuned"]["steady_abs_y_e"]
    return out
