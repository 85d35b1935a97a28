"""Classical baselines: LOS / integral-LOS guidance and a PID heading autopilot, as TensorDict policies.

Guidance (MSS `GNC/LOSchi.m`, `GNC/ILOSpsi.m`; MODEL.md §2; Børhaug, Pavlov & Pettersen 2008):
    LOS   psi_d = gamma_p - atan(y_e / Delta)
    ILOS  psi_d = gamma_p - atan((y_e + kappa * y_int) / Delta),
          y_int' = Delta * y_e / (Delta^2 + (y_e + kappa * y_int)^2), not reset on switching
Heading autopilot (MSS `SIMmariner.m`, Fossen 2021 §15.3.4): PID by pole placement on the Nomoto
model (the Mariner's K = 0.185 1/s, T = 107.3 s; every vessel's own, `vessel_env.ships.vessels`) with
omega_n = 0.05 rad/s:
    ui = -Kp * (e + Td * (r - r_d) + e_int / Ti),  e = ssa(psi - psi_d),
    Kp = 1.45, Td = 36.27 s, Ti = 200 s; conditional integration (no windup while saturated).
The desired yaw rate r_d is the rate of psi_d along the path: the path's own turn rate on an arc
(r - psi_tilde_dot from the observation; 0 on a line) plus the LOS term from the cross-track rate.

With `preview` > 0 (`controller=plos`, the previewing LOS; curved paths) the desired yaw rate takes
the next piece's turn rate once the active piece ends within `preview` metres: the arc's U/R is fed
forward before the arc starts, and 0 before a line starts, so a ship that needs long to change its
turn rate (the tanker) is already turning where the arc begins. The heading set-point stays LOS's on
the active piece. It uses what `env.observe_path_preview` shows a learner: the distance to the piece's
end and the next piece's curvature.

With `reference_model=True` the heading loop is SIMmariner's whole one (MODEL.md §3): the LOS
heading is the set-point of MSS `refModel.m` (3rd order, omega_d = 0.1 rad/s, zeta_d = 1, desired
rate saturated at 1 deg/s, Euler), whose psi_d, r_d, a_d feed the PID plus the Nomoto
feed-forward (T/K) a_d + (1/K) r_d. SIMmariner's extra 1 s first-order filter on the command is
left out: at the 1 s control interval its Euler step is a one-step delay.

The controller state (y_int, e_int) lives in the TensorDict under ("los", ...) and is cleared
where `is_init` is set (an episode start), so the baselines run through the same env and rollout
as a trained actor.
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from vessel_env.ships.mariner import DELTA_MAX, L_PP
from vessel_env.ships.mariner import U0_NOMINAL as MARINER_U0
from vessel_env.ships.vessels import MARINER, VESSELS, steady_speed
from vessel_env.task.env import PIECES_KEY
from vessel_env.task.path import PIECE_FIELDS, piece_at, piece_errors, wrap_to_pi
from vessel_env.task.sse import episode_starts

NOMOTO_K = MARINER.nomoto_K  # 1/s, SIMmariner's Nomoto gain for the Mariner (MODEL.md §1.9)
NOMOTO_T = MARINER.nomoto_T  # s, SIMmariner's Nomoto time constant


@dataclass
class LOSConfig:
    """LOS/ILOS and the heading PID; the defaults are the Mariner's (`for_vessel` gives any vessel's)."""

    lookahead: float = 3.0 * L_PP  # m, Delta: three ship lengths (Martinsen & Lekkas 2018)
    kappa: float = 0.0  # ILOS integral gain; 0 gives plain LOS
    omega_n: float = 0.05  # rad/s, heading-loop natural frequency for the pole placement
    zeta: float = 1.0
    # the heading loop's integral term (SIMmariner's T_i = 10 / omega_n); off, the loop is a PD
    heading_integral: bool = True
    reference_model: bool = False  # SIMmariner's reference model and feed-forward (module docstring)
    omega_ref: float = 0.1  # rad/s, reference model's natural frequency (SIMmariner)
    zeta_ref: float = 1.0
    r_max: float = math.radians(1.0)  # rad/s, the reference model's rate limit
    nomoto_K: float = NOMOTO_K  # 1/s, the vessel's Nomoto model the PID is placed on
    nomoto_T: float = NOMOTO_T  # s
    delta_max: float = DELTA_MAX  # rad, the vessel's rudder limit (the command's saturation)
    # m, the distance before the active piece's end from which the next piece is the path (0: off)
    preview: float = 0.0
    # m/s, the surge speed the observation's u is relative to (the turn-rate feed-forward of `preview`)
    nominal_speed: float = MARINER_U0

    @classmethod
    def for_vessel(cls, name: str, **overrides) -> LOSConfig:
        """The LOS of a vessel: look-ahead 3 of its lengths, its Nomoto model and rudder limit."""
        v = VESSELS[name]
        values = dict(
            lookahead=3.0 * v.length,
            nomoto_K=v.nomoto_K,
            nomoto_T=v.nomoto_T,
            delta_max=v.delta_max,
            nominal_speed=_nominal_speed(name),
        )
        return cls(**{**values, **overrides})

    def __post_init__(self) -> None:
        for key in vars(self):
            value = getattr(self, key)
            if isinstance(value, float) and not math.isfinite(value):
                raise ValueError(f"los.{key} must be finite, got {value!r}")
        positive = ("lookahead", "omega_n", "zeta", "omega_ref", "zeta_ref", "r_max", "nomoto_K", "nomoto_T")
        for key in (*positive, "delta_max"):
            if getattr(self, key) <= 0:
                raise ValueError(f"los.{key} must be > 0, got {getattr(self, key)!r}")
        if self.kappa < 0:
            raise ValueError(f"los.kappa must be >= 0, got {self.kappa!r}")
        if self.preview < 0:
            raise ValueError(f"los.preview must be >= 0 m, got {self.preview!r}")
        if self.preview > 0 and self.reference_model:
            raise ValueError("los.preview needs the plain heading loop (los.reference_model=false)")
        if self.gains[1] < 0:  # 2 zeta omega_n below 1/T: the placement asks for a negative derivative time
            raise ValueError(
                f"los.omega_n * los.zeta must be >= 1 / (2 T) = {1 / (2 * self.nomoto_T):.4g} rad/s for this vessel "
                f"(else the PID's derivative time is negative), got omega_n={self.omega_n!r}, zeta={self.zeta!r}"
            )

    @property
    def gains(self) -> tuple[float, float, float]:
        """(Kp, Td s, Ti s) by pole placement on the Nomoto model (MSS SIMmariner); Ti infinite (no
        integral term) without `heading_integral`."""
        K, T = self.nomoto_K, self.nomoto_T
        kp = T / K * self.omega_n**2
        td = T / (K * kp) * (2 * self.zeta * self.omega_n - 1 / T)
        return kp, td, 10.0 / self.omega_n if self.heading_integral else math.inf


@functools.cache
def _nominal_speed(name: str) -> float:
    return steady_speed(name)


def previewed_turn_rate(
    td: TensorDictBase, gamma_p_dot: torch.Tensor, preview: float, nominal_speed: float
) -> torch.Tensor:
    """The path's turn rate d(gamma_p)/dt (rad/s) the previewing LOS feeds forward: the next piece's
    (its curvature times the speed along the path) where the active piece of a curved path ends within
    `preview` m, else `gamma_p_dot`, the active piece's. Reads the ship's position and the pieces in `td`;
    on a straight-line path (no pieces) `gamma_p_dot` unchanged."""
    pieces = td.get(PIECES_KEY, None)
    if pieces is None:
        return gamma_p_dot
    ship, index, obs = td["ship"], td["wp_index"], td["observation"]
    here = piece_errors(ship["x"], ship["y"], pieces, index)
    take = (here.length - here.x_e < preview) & (index + 1 < pieces.shape[-2])
    kappa_next = piece_at(pieces, index + 1)[..., PIECE_FIELDS.index("kappa")]
    psi_tilde, surge, v = obs[..., 2], nominal_speed + obs[..., 4], obs[..., 5]
    along = surge * torch.cos(psi_tilde) - v * torch.sin(psi_tilde)
    return torch.where(take, kappa_next * along, gamma_p_dot)


def los_heading(gamma_p: torch.Tensor, y_e: torch.Tensor, lookahead: float, y_int: torch.Tensor, kappa: float):
    """Desired heading (rad, unwrapped as MSS) of (I)LOS, and the rate of y_int (m/s)."""
    e = y_e + kappa * y_int
    psi_d = gamma_p - torch.atan(e / lookahead)
    y_int_dot = lookahead * y_e / (lookahead**2 + e**2)
    return psi_d, y_int_dot


class LOSAutopilot(TensorDictModuleBase):
    """LOS (kappa = 0) or ILOS guidance with the PID heading autopilot; writes "action"."""

    def __init__(self, cfg: LOSConfig, control_interval: float) -> None:
        super().__init__()
        # ("ship", "r") too when present: on an arc the observation's 4th entry is psi_tilde_dot, not r
        self.in_keys = ["y_e", "gamma_p", "psi_tilde", "observation", "is_init"]
        self.out_keys = ["action", ("los", "y_int"), ("los", "e_int")]
        if cfg.reference_model:
            self.out_keys += [("los", "psi_d"), ("los", "r_d"), ("los", "a_d")]
        self.cfg = cfg
        self.h = control_interval

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        cfg, h = self.cfg, self.h
        # in a sea the env's measured signals, which carry the wave-frequency motion, as a real autopilot's
        seen = td.get("measured", None)
        y_e, gamma_p, psi_tilde = ((td if seen is None else seen)[k] for k in ("y_e", "gamma_p", "psi_tilde"))
        obs = td["observation"]
        r = td.get(("ship", "r"), obs[..., 3]) if seen is None else seen["r"]
        y_e_dot = obs[..., 1]
        gamma_p_dot = r - obs[..., 3]  # psi_tilde_dot = r - gamma_p_dot: exactly 0 on a straight line
        zero = torch.zeros_like(y_e)
        fresh = episode_starts(td, self).reshape(y_e.shape)
        y_int = torch.where(fresh, zero, td.get(("los", "y_int"), zero))
        e_int = torch.where(fresh, zero, td.get(("los", "e_int"), zero))
        if cfg.preview > 0:
            gamma_p_dot = previewed_turn_rate(td, gamma_p_dot, cfg.preview, cfg.nominal_speed)

        psi_los, y_int_dot = los_heading(gamma_p, y_e, cfg.lookahead, y_int, cfg.kappa)
        kp, td_, ti = cfg.gains
        if cfg.reference_model:
            psi = psi_tilde + gamma_p
            psi_d = torch.where(fresh, psi, td.get(("los", "psi_d"), psi))
            r_d = torch.where(fresh, r, td.get(("los", "r_d"), r))
            a_d = torch.where(fresh, zero, td.get(("los", "a_d"), zero))
            e = wrap_to_pi(psi - psi_d)
            feed_forward = (cfg.nomoto_T * a_d + r_d) / cfg.nomoto_K
            u = feed_forward - kp * (e + td_ * (r - r_d) + e_int / ti)
            w, z = cfg.omega_ref, cfg.zeta_ref  # refModel.m, advanced by Euler
            jerk = w**3 * wrap_to_pi(psi_los - psi_d) - (2 * z + 1) * w**2 * r_d - (2 * z + 1) * w * a_d
            td.set(("los", "psi_d"), psi_d + h * r_d)
            td.set(("los", "r_d"), (r_d + h * a_d).clamp(-cfg.r_max, cfg.r_max))
            td.set(("los", "a_d"), a_d + h * jerk)
        else:
            # heading error from psi_tilde = ssa(psi - gamma_p), so no unwrapped heading is needed
            e = wrap_to_pi(psi_tilde + gamma_p - psi_los)
            ey = y_e + cfg.kappa * y_int
            # d/dt of gamma_p - atan(y_e / Delta): the path's turn rate (0 on a line) and the LOS term
            r_d = gamma_p_dot + -cfg.lookahead * y_e_dot / (cfg.lookahead**2 + ey**2)
            u = -kp * (e + td_ * (r - r_d) + e_int / ti)
        ui = u.clamp(-cfg.delta_max, cfg.delta_max)
        saturated = (u.abs() > cfg.delta_max) & (torch.sign(e) == -torch.sign(u))
        td.set("action", ui.unsqueeze(-1))
        td.set(("los", "y_int"), y_int + h * y_int_dot)
        td.set(("los", "e_int"), torch.where(saturated, e_int, e_int + h * e))
        return td


def los_policy(
    lookahead: float | None = None,
    kappa: float = 0.0,
    control_interval: float = 1.0,
    reference_model: bool = False,
    vessel: str = "mariner",
) -> LOSAutopilot:
    """LOS (kappa = 0) or ILOS with the SIMmariner heading PID (and with `reference_model` its
    reference model and feed-forward), as a TensorDict policy, for a vessel (look-ahead 3 of its
    lengths unless given, PID placed on its Nomoto model, its rudder limit)."""
    overrides = {} if lookahead is None else {"lookahead": lookahead}
    cfg = LOSConfig.for_vessel(vessel, kappa=kappa, reference_model=reference_model, **overrides)
    return LOSAutopilot(cfg, control_interval)


# --- the guidance a run compares with: the paper's, or tuned per vessel and path -----------------
TUNED_FILE = Path(__file__).with_name("tuned_guidance.json")  # written by pipelines/tune_los.py


class GuidanceKind(StrEnum):
    paper = "paper"  # 3 ship lengths, SIMmariner's PID placement (omega_n 0.05 rad/s, zeta 1), ILOS kappa 1
    tuned = "tuned"  # the vessel's and path's tuned values (tuned_guidance.json; docs/baselines.md)


# "plos", the previewing LOS, is ours, not the paper's: `guidance=paper` gives it the paper's LOS with the
# next piece's turn rate fed forward from one look-ahead (3 ship lengths) before the active one ends
PAPER_GUIDANCE = {
    "los": {"lookahead_lengths": 3.0, "omega_n": 0.05, "zeta": 1.0, "kappa": 0.0, "heading_integral": True},
    "ilos": {"lookahead_lengths": 3.0, "omega_n": 0.05, "zeta": 1.0, "kappa": 1.0, "heading_integral": True},
    "plos": {
        "lookahead_lengths": 3.0,
        "omega_n": 0.05,
        "zeta": 1.0,
        "kappa": 0.0,
        "heading_integral": True,
        "preview_lengths": 3.0,
    },
}


def tuned_guidance() -> dict:
    """The committed tuned LOS and ILOS: {vessel: {path: {"los": {...}, "ilos": {...}}}}."""
    return json.loads(TUNED_FILE.read_text()) if TUNED_FILE.is_file() else {}


@dataclass
class GuidanceConfig:
    """`guidance=paper|tuned`: the LOS / ILOS the training's bar, evaluate, play and transfer use.

    `paper` is the paper's LOS (3 ship lengths) with MSS SIMmariner's heading PID placed on the
    vessel's Nomoto model; `tuned` the values found by `pipelines/tune_los.py` for the vessel and
    path kind (line, curved). A value set here replaces the kind's for LOS and ILOS alike.
    """

    kind: GuidanceKind = GuidanceKind.tuned
    lookahead_lengths: float | None = None  # Delta in ship lengths
    omega_n: float | None = None  # rad/s, the heading loop's natural frequency (pole placement)
    zeta: float | None = None  # the heading loop's damping
    ilos_kappa: float | None = None  # ILOS's integral gain (LOS has none)
    # the previewing LOS's distance, in ship lengths, before a piece's end from which it feeds the next
    # piece's turn rate forward
    preview_lengths: float | None = None
    # the heading loop's integral term on (a PID) or off (a PD); None: the kind's (the paper's: on)
    heading_integral: bool | None = None
    # the tuned entry's conditions: "calm", or "all", the values tuned under disturbances=all (which sets it)
    disturbances: str = "calm"

    def __post_init__(self) -> None:
        try:
            self.kind = GuidanceKind(self.kind)
        except ValueError:
            raise ValueError(
                f"guidance.kind must be one of {[k.value for k in GuidanceKind]}, got {self.kind!r}"
            ) from None
        for key in ("lookahead_lengths", "omega_n", "zeta", "preview_lengths"):
            value = getattr(self, key)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise ValueError(f"guidance.{key} must be finite and > 0, got {value!r}")
        if self.ilos_kappa is not None and not (math.isfinite(self.ilos_kappa) and self.ilos_kappa >= 0):
            raise ValueError(f"guidance.ilos_kappa must be finite and >= 0, got {self.ilos_kappa!r}")
        if self.disturbances not in ("calm", "all"):
            raise ValueError(f"guidance.disturbances must be one of ['calm', 'all'], got {self.disturbances!r}")

    def values(self, vessel: str, path: str, controller: str = "los") -> dict[str, float | bool]:
        """lookahead_lengths, omega_n, zeta, kappa and heading_integral of `controller` ("los", "ilos" or
        "plos") for a vessel:path, and for "plos" its preview_lengths (an entry tuned without the choice
        of heading loop has the integral term)."""
        if self.kind == GuidanceKind.paper:
            base = dict(PAPER_GUIDANCE[controller])
        else:
            calm = self.disturbances == "calm"
            key = controller if calm else f"{controller}@{self.disturbances}"
            entry = tuned_guidance().get(vessel, {}).get(path, {}).get(key)
            if entry is None:
                where = "" if calm else f" under disturbances={self.disturbances}"
                raise ValueError(
                    f"guidance=tuned has no tuned {controller.upper()} for vessel={vessel} path={path}{where} "
                    f"({TUNED_FILE.name}); tune it with: python pipelines/tune_los.py vessel={vessel} "
                    f"path_kind={path} controller={controller}" + ("" if calm else f" disturbances={self.disturbances}")
                )
            keys = ["lookahead_lengths", "omega_n", "zeta", "kappa"] + ["preview_lengths"] * (controller == "plos")
            base = {k: float(entry[k]) for k in keys} | {"heading_integral": bool(entry.get("heading_integral", True))}
        given = {"lookahead_lengths": self.lookahead_lengths, "omega_n": self.omega_n, "zeta": self.zeta}
        given["heading_integral"] = self.heading_integral
        if controller == "plos":
            given["preview_lengths"] = self.preview_lengths
        base |= {k: v for k, v in given.items() if v is not None}
        if controller == "ilos" and self.ilos_kappa is not None:
            base["kappa"] = self.ilos_kappa
        return base

    def los_config(self, vessel: str, path: str, controller: str = "los", **extra) -> LOSConfig:
        v = self.values(vessel, path, controller)
        length = VESSELS[vessel].length
        return LOSConfig.for_vessel(
            vessel,
            lookahead=v["lookahead_lengths"] * length,
            kappa=v["kappa"],
            omega_n=v["omega_n"],
            zeta=v["zeta"],
            heading_integral=v["heading_integral"],
            preview=v.get("preview_lengths", 0.0) * length,
            **extra,
        )

    def policy(self, vessel: str, path: str, control_interval: float, controller: str = "los") -> LOSAutopilot:
        return LOSAutopilot(self.los_config(vessel, path, controller), control_interval)

    def label(self, controller: str = "los") -> str:
        return f"{controller.upper()}, {self.kind.value}"


def path_key(path) -> str:
    """The tuned table's path kind of a `PathConfig`: "curved" (arcs between legs) or "line"."""
    return "curved" if path.turn_radius > 0 else "line"


def bar_controllers(conf) -> dict[str, tuple[GuidanceConfig, str]]:
    """The LOS controllers a training's bar is the strongest of, by its metrics row, for a training
    config `conf` (its guidance, path and observation): the configured guidance as "los"; with tuned
    guidance the paper's LOS (3 ship lengths) as "los_paper"; on a curved path whose preview the agent
    observes, the previewing LOS (the same information) as "los_preview". Each is (guidance, controller)
    for `GuidanceConfig.policy`."""
    bars = {"los": (conf.guidance, "los")}
    if conf.guidance.kind != GuidanceKind.paper:
        bars["los_paper"] = (GuidanceConfig(kind=GuidanceKind.paper), "los")
    if conf.env.observe_path_preview and path_key(conf.env.path) == "curved":
        bars["los_preview"] = (conf.guidance, "plos")
    return bars
