"""Typed configuration of the path-following task: environment, path, reward, current and SSE.

These dataclasses are the single source of defaults. Hydra registers them as config groups
(`vessel_env.training.config`), and Python users pass them straight to `ShipPathEnv`. Values
are checked in `__post_init__`, which runs both on direct construction and when Hydra's config is
turned into objects (`OmegaConf.to_object`), so an impossible value fails before anything runs,
naming its key. Degrees appear only here, with a `_deg` suffix; everything inside is SI/radians.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields, replace
from enum import Enum, StrEnum

from vessel_env.ships import tanker
from vessel_env.ships.mariner import U0_NOMINAL
from vessel_env.ships.vessels import VESSELS, steady_speed


def _require(ok: bool, key: str, message: str, value: object) -> None:
    if not ok:
        raise ValueError(f"{key} {message}, got {value!r}")


def _require_finite(cfg: object, group: str) -> None:
    """Every number of a config dataclass (and of its lists) is finite: inf and nan name their key.

    The range checks compare with > and >=, which inf passes and nan fails silently only in some
    directions; this runs first in every `__post_init__`.
    """
    for f in fields(cfg):
        value = getattr(cfg, f.name)
        items = value if isinstance(value, list) else [value]
        flat = [x for item in items for x in (item if isinstance(item, list) else [item])]
        for x in flat:
            if isinstance(x, float) and not math.isfinite(x):
                raise ValueError(f"{group}.{f.name} must be finite, got {value!r}")


def _enum(key: str, cls: type[Enum], value: object) -> Enum:
    """Accept an enum member or its name (direct construction passes strings)."""
    try:
        return cls(value)
    except ValueError:
        raise ValueError(f"{key} must be one of {[m.value for m in cls]}, got {value!r}") from None


class RewardKind(StrEnum):
    boundary = "boundary"
    gaussian = "gaussian"


class RudderRateOn(StrEnum):
    actual = "actual"  # the actual rudder's rate (after the rate limit), which eq. 10 does not observe
    command = "command"  # the change of the commanded rudder between control steps


class CurrentKind(StrEnum):
    none = "none"
    fixed = "fixed"
    random = "random"
    gauss_markov = "gauss_markov"  # random's mean, drifting about it (MSS oceanCurrents.m 'stochastic')


class WindKind(StrEnum):
    none = "none"
    constant = "constant"  # a steady wind per ship, its speed and direction drawn at each reset
    gusty = "gusty"  # constant's mean wind with Gauss-Markov gusts of its speed and direction


class WavesKind(StrEnum):
    none = "none"
    jonswap = "jonswap"  # a long-crested JONSWAP sea per ship, its Hs, peak period and direction drawn at each reset


class PathKind(StrEnum):
    random_line = "random_line"
    waypoints = "waypoints"
    random_waypoints = "random_waypoints"


class VesselName(StrEnum):
    mariner = "mariner"
    container = "container"
    tanker = "tanker"


class Integrator(StrEnum):
    rk4 = "rk4"
    euler = "euler"


class DType(StrEnum):
    float32 = "float32"
    float64 = "float64"


@dataclass
class RewardConfig:
    """Reward of §3.3: `kind` picks the tracking term the agent is trained on; all terms are logged."""

    kind: RewardKind = RewardKind.boundary
    b: float = 10.0  # m, half-width of the boundary reward's band
    a: float = 1.0  # peak of the Gaussian reward, per step
    sigma: float = 10.0  # m, standard deviation of the Gaussian reward
    c_delta_dot: float = 0.0  # weight of the rudder-rate penalty -c * delta_dot^2, per (deg/s)^2
    # what delta_dot is: the actual rudder's mean rate over the step (the paper's), or the commanded
    # rudder's change since the previous step over the control interval (env.observe_previous_action
    # shows the agent that previous command)
    rudder_rate_on: RudderRateOn = RudderRateOn.actual

    def __post_init__(self) -> None:
        _require_finite(self, "reward")
        self.kind = _enum("reward.kind", RewardKind, self.kind)
        self.rudder_rate_on = _enum("reward.rudder_rate_on", RudderRateOn, self.rudder_rate_on)
        _require(self.b > 0, "reward.b", "must be > 0 m", self.b)
        _require(self.sigma > 0, "reward.sigma", "must be > 0 m", self.sigma)
        _require(self.a > 0, "reward.a", "must be > 0", self.a)
        _require(self.c_delta_dot >= 0, "reward.c_delta_dot", "must be >= 0", self.c_delta_dot)


@dataclass
class CurrentConfig:
    """Ocean current in NED, drawn per ship at each reset: stationary (fixed, random), or drifting
    about a random mean (gauss_markov: MSS's bounded Gauss-Markov speed and direction, Fossen 2027
    §10.3.2, `vessel_env.task.currents`, sampled every env.control_interval and linear in between)."""

    kind: CurrentKind = CurrentKind.random
    speed: float = 0.9  # m/s, V_c of the fixed current
    direction_deg: float = 45.0  # deg, beta_c of the fixed current (direction it flows towards)
    speed_min: float = 0.0  # m/s, random current (and gauss_markov's mean): V_c ~ U[speed_min, speed_max]
    speed_max: float = 2.0  # m/s; its direction is uniform on the circle
    # gauss_markov: dX = -(X - mean) / T dt + sigma dW for the speed and the direction, saturated at
    # mean +- the deviation (the speed at >= 0); it starts at its mean. The stationary spread of an
    # unsaturated component is sigma sqrt(T / 2): 0.12 m/s and 8.7 deg with these values
    speed_time_constant: float = 300.0  # s
    direction_time_constant: float = 300.0  # s
    speed_diffusion: float = 0.01  # (m/s)/sqrt(s)
    direction_diffusion_deg: float = 0.5  # deg/sqrt(s)
    speed_deviation_max: float = 0.5  # m/s
    direction_deviation_max_deg: float = 30.0  # deg, at most 180

    def __post_init__(self) -> None:
        _require_finite(self, "current")
        self.kind = _enum("current.kind", CurrentKind, self.kind)
        _require(self.speed >= 0, "current.speed", "must be >= 0 m/s", self.speed)
        _require(self.speed_min >= 0, "current.speed_min", "must be >= 0 m/s", self.speed_min)
        _require(self.speed_max >= self.speed_min, "current.speed_max", "must be >= current.speed_min", self.speed_max)
        for key in ("speed_time_constant", "direction_time_constant"):
            _require(getattr(self, key) > 0, f"current.{key}", "must be > 0 s", getattr(self, key))
        for key in ("speed_diffusion", "direction_diffusion_deg", "speed_deviation_max"):
            _require(getattr(self, key) >= 0, f"current.{key}", "must be >= 0", getattr(self, key))
        _require(
            0 <= self.direction_deviation_max_deg <= 180,
            "current.direction_deviation_max_deg",
            "must be in [0, 180] deg (the limits lie within half a turn of the mean)",
            self.direction_deviation_max_deg,
        )

    @property
    def drifts(self) -> bool:
        """Whether the current changes during an episode."""
        return self.kind == CurrentKind.gauss_markov

    @property
    def highest_speed(self) -> float:
        """The fastest current this config gives any ship (m/s); 0 with none."""
        if self.kind == CurrentKind.none:
            return 0.0
        if self.kind == CurrentKind.fixed:
            return self.speed
        return self.speed_max + (self.speed_deviation_max if self.drifts else 0.0)


@dataclass
class WindConfig:
    """Wind over the ships: Blendermann (1994)'s loads on each vessel's projected areas
    (`vessel_env.ships.wind`, the areas in docs/conventions.md) from the wind relative to the moving
    ship, entering each MSS model in its own units. Each ship's wind is drawn at each reset: speed
    V_w ~ U[speed_min, speed_max], direction (towards which it blows, as the current's) ~
    U[direction - spread, direction + spread]; spread 180 is any direction. Gusts (wind=gusty): the
    speed and direction about that mean follow the bounded Gauss-Markov process of the drifting
    current (`vessel_env.task.currents`), sampled every env.control_interval and linear in between."""

    kind: WindKind = WindKind.none
    speed_min: float = 10.0  # m/s
    speed_max: float = 10.0  # m/s
    direction_deg: float = 0.0  # deg, the direction it blows towards (0: towards North)
    direction_spread_deg: float = 180.0  # deg, in [0, 180]
    # gusty: the stationary spread sigma sqrt(T / 2) of an unsaturated component is 2 m/s and 10 deg
    # with these values, bounded at the mean +- the deviations (the speed at >= 0)
    gust_time_constant: float = 30.0  # s, of the speed and the direction
    gust_speed_diffusion: float = 0.516  # (m/s)/sqrt(s)
    gust_direction_diffusion_deg: float = 2.58  # deg/sqrt(s)
    gust_speed_deviation_max: float = 6.0  # m/s
    gust_direction_deviation_max_deg: float = 30.0  # deg, at most 180

    def __post_init__(self) -> None:
        _require_finite(self, "wind")
        self.kind = _enum("wind.kind", WindKind, self.kind)
        _require(self.speed_min >= 0, "wind.speed_min", "must be >= 0 m/s", self.speed_min)
        _require(self.speed_max >= self.speed_min, "wind.speed_max", "must be >= wind.speed_min", self.speed_max)
        _require(
            0 <= self.direction_spread_deg <= 180,
            "wind.direction_spread_deg",
            "must be in [0, 180] deg",
            self.direction_spread_deg,
        )
        _require(self.gust_time_constant > 0, "wind.gust_time_constant", "must be > 0 s", self.gust_time_constant)
        for key in ("gust_speed_diffusion", "gust_direction_diffusion_deg", "gust_speed_deviation_max"):
            _require(getattr(self, key) >= 0, f"wind.{key}", "must be >= 0", getattr(self, key))
        _require(
            0 <= self.gust_direction_deviation_max_deg <= 180,
            "wind.gust_direction_deviation_max_deg",
            "must be in [0, 180] deg",
            self.gust_direction_deviation_max_deg,
        )


@dataclass
class WavesConfig:
    """A long-crested sea per ship (`vessel_env.ships.rao`): a JONSWAP spectrum (Fossen 2021, §10.2.1;
    `vessel_env.task.waves.jonswap`) of significant wave height Hs ~ U[Hs_min, Hs_max] and peak period
    T_p ~ U[peak_period_min, peak_period_max], travelling towards ~ U[direction - spread, direction +
    spread] (from North to East, as the current), drawn at each reset with random component phases.
    The sea is `components` regular waves, one frequency drawn uniformly in each of as many equal bins
    over [frequency_min, frequency_max] (drawn once per env from `frequency_seed`: equal spacing would
    repeat the sea every 2 pi / d_omega seconds). The ship feels the second-order drift loads (Newman's
    approximation; `drift`), and what it measures, the controller's every input, carries the
    first-order wave-frequency motion (`wave_frequency_motion`); the reward, the corridor and the
    waypoint switching see the low-frequency motion."""

    kind: WavesKind = WavesKind.none
    Hs_min: float = 2.0  # m, significant wave height
    Hs_max: float = 2.0  # m
    peak_period_min: float = 9.0  # s, T_p = 2 pi / w_0
    peak_period_max: float = 9.0  # s
    gamma: float = 3.3  # JONSWAP peak-enhancement factor, in [1, 7]
    direction_deg: float = 0.0  # deg, the direction the waves travel towards (0: towards North)
    direction_spread_deg: float = 180.0  # deg, in [0, 180]
    components: int = 40
    frequency_min: float = 0.2  # rad/s
    frequency_max: float = 2.0  # rad/s
    frequency_seed: int = 0
    drift: bool = True  # the second-order drift loads act on the ship
    wave_frequency_motion: bool = True  # the measured position, heading and velocities carry the WF motion

    def __post_init__(self) -> None:
        _require_finite(self, "waves")
        self.kind = _enum("waves.kind", WavesKind, self.kind)
        _require(self.Hs_min >= 0, "waves.Hs_min", "must be >= 0 m", self.Hs_min)
        _require(self.Hs_max >= self.Hs_min, "waves.Hs_max", "must be >= waves.Hs_min", self.Hs_max)
        _require(self.peak_period_min > 0, "waves.peak_period_min", "must be > 0 s", self.peak_period_min)
        _require(
            self.peak_period_max >= self.peak_period_min,
            "waves.peak_period_max",
            "must be >= waves.peak_period_min",
            self.peak_period_max,
        )
        _require(1 <= self.gamma <= 7, "waves.gamma", "must be in [1, 7]", self.gamma)
        _require(
            0 <= self.direction_spread_deg <= 180,
            "waves.direction_spread_deg",
            "must be in [0, 180] deg",
            self.direction_spread_deg,
        )
        _require(self.components >= 1, "waves.components", "must be >= 1", self.components)
        _require(self.frequency_min > 0, "waves.frequency_min", "must be > 0 rad/s", self.frequency_min)
        _require(
            self.frequency_max > self.frequency_min,
            "waves.frequency_max",
            "must be > waves.frequency_min",
            self.frequency_max,
        )

    @property
    def on(self) -> bool:
        return self.kind != WavesKind.none


@dataclass
class SSEConfig:
    """Steady-state-error compensation (§3.5): y_e + k_i * integral(y_e dt), clamped to +-limit,
    integrated only while |y_e| < band and restarted at waypoint switches (`vessel_env.task.sse`)."""

    enabled: bool = False
    k_i: float = 0.01  # 1/s, integral gain
    limit: float = 30.0  # m, anti-windup clamp on the compensation
    band: float = 20.0  # m, integrate only while |y_e| is below this (no windup on an approach)
    rate_band: float = 0.2  # m/s, ... and |y_e_dot| below this (near a steady state)
    reset_on_switch: bool = True  # restart the integral at a waypoint switch

    def __post_init__(self) -> None:
        _require_finite(self, "sse")
        _require(self.k_i >= 0, "sse.k_i", "must be >= 0 1/s", self.k_i)
        _require(self.limit > 0, "sse.limit", "must be > 0 m", self.limit)
        _require(self.band > 0, "sse.band", "must be > 0 m", self.band)
        _require(self.rate_band > 0, "sse.rate_band", "must be > 0 m/s", self.rate_band)


@dataclass
class VesselConfig:
    """Which MSS ship is simulated (`vessel_env.ships.vessels`), and its operating point."""

    name: VesselName = VesselName.mariner
    # rpm, shaft speed held by the container ship and the tanker (None: the vessel's nominal 80 rpm);
    # the Mariner has no shaft state (its speed is env.U0)
    shaft_rpm: float | None = None
    water_depth: float = 100.0  # m, the tanker's water depth (at least 18.5 m; draft 18.46 m)

    def __post_init__(self) -> None:
        _require_finite(self, "vessel")
        self.name = _enum("vessel.name", VesselName, self.name)
        model = VESSELS[self.name.value]
        if self.shaft_rpm is not None:
            _require(
                model.shaft_rpm_max is not None,
                "vessel.shaft_rpm",
                f"must be null for the {self.name.value} (it has no shaft state; its speed is env.U0)",
                self.shaft_rpm,
            )
            _require(
                0 < self.shaft_rpm <= model.shaft_rpm_max,
                "vessel.shaft_rpm",
                f"must be in (0, {model.shaft_rpm_max}] rpm for the {self.name.value}",
                self.shaft_rpm,
            )
        _require(
            self.water_depth >= tanker.DEPTH_MIN,
            "vessel.water_depth",
            f"must be at least {tanker.DEPTH_MIN} m (the tanker's draft is {tanker.DRAFT} m)",
            self.water_depth,
        )

    @property
    def model(self):
        return VESSELS[self.name.value]

    @property
    def rpm(self) -> float | None:
        """The shaft speed held, rpm (None for the Mariner)."""
        return self.model.shaft_rpm if self.shaft_rpm is None else self.shaft_rpm

    def nominal_speed(self, U0: float = U0_NOMINAL) -> float:
        """m/s, straight-running speed through the water at the operating point (the Mariner: U0)."""
        return steady_speed(self.name.value, self.rpm, self.water_depth, U0)


@dataclass
class PathConfig:
    """The path each episode follows: a random-bearing line, the same given waypoints for all, or
    random waypoints; with `turn_radius` > 0 every corner is rounded by a circular arc (a curved
    path, `vessel_env.task.path`), else the legs are straight with waypoint switching."""

    kind: PathKind = PathKind.random_line
    length: float = 20_000.0  # m, length of a random line (longer than an episode's run)
    waypoints: list[list[float]] = field(default_factory=list)  # [[x_north, y_east], ...] in m
    switch_radius: float = 400.0  # m, switch when the distance left on a segment is below this (straight legs)
    turn_radius: float = 0.0  # m, radius of the arcs joining the legs; 0 = straight legs
    # random_waypoints: `legs` legs from the origin in a random first direction, each of a length
    # drawn in [leg_length_min, leg_length_max] m, turning by +-[turn_deg_min, turn_deg_max] deg
    legs: int = 4
    leg_length_min: float = 2500.0
    leg_length_max: float = 3500.0
    turn_deg_min: float = 30.0
    turn_deg_max: float = 90.0

    def __post_init__(self) -> None:
        _require_finite(self, "env.path")
        self.kind = _enum("path.kind", PathKind, self.kind)
        _require(self.length > 0, "path.length", "must be > 0 m", self.length)
        _require(self.switch_radius >= 0, "path.switch_radius", "must be >= 0 m", self.switch_radius)
        _require(self.turn_radius >= 0, "path.turn_radius", "must be >= 0 m", self.turn_radius)
        if self.kind == PathKind.waypoints:
            _require(len(self.waypoints) >= 2, "path.waypoints", "needs at least 2 waypoints", self.waypoints)
            for wp in self.waypoints:
                _require(len(wp) == 2, "path.waypoints", "entries must be [x_north, y_east]", wp)
            lengths = [math.dist(p, q) for p, q in zip(self.waypoints[:-1], self.waypoints[1:], strict=True)]
            _require(min(lengths) > 0, "path.waypoints", "must not repeat a waypoint", self.waypoints)
            if self.turn_radius > 0:
                self._check_fillets(lengths)
            else:
                _require(
                    self.switch_radius <= min(lengths),
                    "path.switch_radius",
                    f"must not exceed the shortest segment ({min(lengths):.1f} m)",
                    self.switch_radius,
                )
        if self.kind == PathKind.random_waypoints:
            _require(self.legs >= 1, "path.legs", "must be >= 1", self.legs)
            _require(self.leg_length_min > 0, "path.leg_length_min", "must be > 0 m", self.leg_length_min)
            _require(
                self.leg_length_max >= self.leg_length_min,
                "path.leg_length_max",
                "must be >= path.leg_length_min",
                self.leg_length_max,
            )
            _require(self.turn_deg_min >= 0, "path.turn_deg_min", "must be >= 0 deg", self.turn_deg_min)
            _require(
                self.turn_deg_min <= self.turn_deg_max < 180,
                "path.turn_deg_max",
                "must be in [path.turn_deg_min, 180) deg",
                self.turn_deg_max,
            )
            cut = self.turn_radius * math.tan(math.radians(self.turn_deg_max) / 2)
            _require(
                2 * cut <= self.leg_length_min,
                "path.leg_length_min",
                f"must hold two arcs of path.turn_radius at path.turn_deg_max (>= {2 * cut:.1f} m)",
                self.leg_length_min,
            )

    def _check_fillets(self, lengths: list[float]) -> None:
        """Every leg must be long enough for the arcs at both its ends."""
        cuts = [0.0]
        for p, q, r in zip(self.waypoints[:-2], self.waypoints[1:-1], self.waypoints[2:], strict=True):
            a = math.atan2(q[1] - p[1], q[0] - p[0])
            b = math.atan2(r[1] - q[1], r[0] - q[0])
            turn = abs(math.remainder(b - a, 2 * math.pi))
            _require(turn < math.pi - 1e-9, "path.waypoints", "must not turn back on themselves", self.waypoints)
            cuts.append(self.turn_radius * math.tan(turn / 2))
        cuts.append(0.0)
        for k, length in enumerate(lengths):
            _require(
                cuts[k] + cuts[k + 1] <= length + 1e-9,
                "path.turn_radius",
                f"is too large for leg {k} ({length:.1f} m long; its arcs need {cuts[k] + cuts[k + 1]:.1f} m)",
                self.turn_radius,
            )

    @property
    def curved(self) -> bool:
        return self.turn_radius > 0


@dataclass
class EnvConfig:
    """Simulation, episode and start distribution of the path-following task."""

    num_envs: int = 16  # ships simulated side by side
    control_interval: float = 1.0  # s, time between two rudder commands (one env step)
    sub_step: float = 0.1  # s, integrator step inside a control interval
    integrator: Integrator = Integrator.rk4
    episode_length: float = 1000.0  # s, then the episode is truncated
    U0: float = U0_NOMINAL  # m/s, nominal speed of mariner.m
    start_cross_track_max: float = 100.0  # m, |y_e| at reset drawn uniformly up to this
    start_heading_error_max_deg: float = 45.0  # deg, |psi - gamma_p| at reset drawn up to this
    # m, the episode terminates when |y_e| exceeds this: wide enough to recover from any start
    # (a 45 deg heading error away from the path at 100 m needs ~300 m), narrow enough that a lost
    # ship is reset instead of wandering for the rest of its 1000 s without reward
    corridor: float = 500.0
    dtype: DType = DType.float32
    # torch.compile the control step (one graph: sub-steps, path, rewards, SSE), and in training the
    # collection step around it; conf/config.yaml turns it on for training runs
    compile: bool = False
    validate_actions: bool = True  # raise on NaN actions (costs one device sync per step)
    # append the actual rudder angle (rad, in the command's sign: positive turns to starboard) to the
    # observation as a 7th entry. Eq. 10 leaves it out, but the rudder-rate penalty acts on it: without
    # it the agent cannot see what it is penalised for (docs/reproduction.md, claim 2)
    observe_rudder: bool = False
    # append the previous rudder command (rad, the action of the step before; at a start the actual
    # rudder angle) after the other entries: what a penalty on the commanded change
    # (reward.rudder_rate_on=command) is computed from
    observe_previous_action: bool = False
    # append the ship's yaw rate r (rad/s) last. Eq. 10's psi_tilde_dot is r on a line, but on an arc it
    # is r less the path's turn rate, which the six entries then leave unobserved (LOS reads r)
    observe_yaw_rate: bool = False
    # append a preview of the path last: the distance (m) to the end of the active segment or piece, and
    # the next piece's curvature (1/m; 0 on straight-line paths). Eq. 10 shows the path only where the
    # ship is; a ship whose turn takes longer than the approach (the tanker onto a 2 km arc) cannot
    # follow an arc it does not see coming
    observe_path_preview: bool = False
    path: PathConfig = field(default_factory=PathConfig)

    def __post_init__(self) -> None:
        _require_finite(self, "env")
        self.integrator = _enum("env.integrator", Integrator, self.integrator)
        self.dtype = _enum("env.dtype", DType, self.dtype)
        if isinstance(self.path, dict):
            self.path = PathConfig(**self.path)
        _require(self.num_envs >= 1, "env.num_envs", "must be >= 1", self.num_envs)
        _require(self.sub_step > 0, "env.sub_step", "must be > 0 s", self.sub_step)
        _require(self.control_interval > 0, "env.control_interval", "must be > 0 s", self.control_interval)
        n = self.control_interval / self.sub_step
        _require(
            abs(n - round(n)) < 1e-9 and round(n) >= 1,
            "env.control_interval",
            f"must be a whole multiple of env.sub_step ({self.sub_step} s)",
            self.control_interval,
        )
        _require(self.episode_length > 0, "env.episode_length", "must be > 0 s", self.episode_length)
        _require(self.U0 > 0, "env.U0", "must be > 0 m/s", self.U0)
        _require(
            self.start_cross_track_max >= 0, "env.start_cross_track_max", "must be >= 0 m", self.start_cross_track_max
        )
        _require(
            0 <= self.start_heading_error_max_deg <= 180,
            "env.start_heading_error_max_deg",
            "must be in [0, 180] deg",
            self.start_heading_error_max_deg,
        )
        _require(self.corridor > 0, "env.corridor", "must be > 0 m", self.corridor)

    @classmethod
    def for_vessel(cls, name: str, **values) -> EnvConfig:
        """The env config of a vessel's task (`VESSEL_TASKS`), other keys from `values` or the defaults."""
        if name not in VESSEL_TASKS:
            raise ValueError(f"vessel.name must be one of {sorted(VESSEL_TASKS)}, got {name!r}")
        return cls(**{**VESSEL_TASKS[name].env_values(), **values})

    @property
    def substeps(self) -> int:
        return round(self.control_interval / self.sub_step)

    @property
    def steps_per_episode(self) -> int:
        """Control steps of one episode: episode_length / control_interval, rounded up (the last step may
        run past the length); the tolerance keeps 2.1 s / 0.7 s at 3 steps (the division gives 3.0000000000000004)."""
        return math.ceil(self.episode_length / self.control_interval - 1e-9)


@dataclass(frozen=True)
class VesselTask:
    """A vessel's task: its start distribution, corridor and episode length (the `env.*` keys of the
    same names; `vessel=<name>` sets them, `EnvConfig.for_vessel` gives them to Python users).

    The Mariner's are the paper's setting, EnvConfig's defaults. A vessel keeps them where they fit,
    that is where its own LOS recovers from the worst start (a heading error away from the path at the
    largest offset) inside the corridor. The container does (its worst start peaks at 485 m of 500).
    The tanker does not: from 100 m and 45 deg it peaks at 865 m and needs 774-870 s to settle, and a
    quarter of its ships left the 500 m corridor under any LOS. Its task is the Mariner's in its own
    units: distances in ship lengths, the episode in yaw time constants (Nomoto T, the one its heading
    autopilot is placed on), and the largest start heading error (in 5 deg steps) that keeps the
    corridor at least 1.59x the worst start's peak |y_e|, the Mariner's margin. The measurement:
    `python -m vessel_env.study.recovery`, docs/vessels/task.md.

    `iterations` and `iterations_curved` are the training budget on straight-line and on curved paths
    (`train.iterations` when it is left unset), in iterations of one episode per ship. The default DDPG
    first beats the bar after 3-7 of them on the Mariner's paths, 4-9 on the container's and 3-9 on the
    tanker's lines, so 12 leaves it room to settle; on the Mariner's curved paths two of ten seeds
    ended at 0.99 of the bar after 12 and every seed above it after 18; on the tanker's curved paths it was still far
    below the previewing LOS and rising after 12, passed it on 7 of 10 seeds by 24, every one of them
    still rising, and on 9 of 10 by 36 (docs/learners/task_settings.md).

    `annealing_curved` is the share of that budget over which the OU exploration noise falls to its end
    on curved paths (where exploration.annealing_frames is unset). Every tanker curve rose mostly in
    its last third, as the noise got small; annealed over its first 12 iterations its seeds ended
    higher (docs/learners/task_settings.md), so the tanker's 36 iterations anneal over their first third.

    `exploration_scale` multiplies the OU noise's sigma (exploration.sigma_scale, where unset). The
    DDPG preset's sigma was searched on the Mariner's +-40 deg rudder; on the container's +-10 deg one it
    is a stationary rudder noise of ~31 deg, which holds the rudder at its limits. Scaled to the same
    share of its rudder (0.25) the container's seeds ended higher, every one above the bar on its
    curved paths. The tanker keeps 1: scaled, its seeds ended lower on lines and on curved paths
    (docs/learners/task_settings.md).

    `gamma` is the learner's discount per 1 s control step (`agent.gamma`, which `vessel=<name>` sets
    for every agent). The paper's 0.99 weighs rewards over 1 / (1 - gamma) = 100 s, 0.93 of the
    Mariner's T. A vessel with a longer T gets the same horizon in its own T (the tanker's 0.9957, about
    2.3 T of 100 s); a shorter one keeps 0.99, since a horizon shortened to the container's T learned
    worse on each of 3 seeds (docs/learners.md).
    """

    start_cross_track_max: float  # m
    start_heading_error_max_deg: float  # deg
    corridor: float  # m
    episode_length: float  # s
    gamma: float = 0.99  # discount per control step: agent.gamma
    iterations: int = 12  # the training budget on straight-line paths: train.iterations
    iterations_curved: int = 12  # and on curved paths
    # the share of the budget over which the OU noise anneals to its end (where
    # exploration.annealing_frames is unset) on curved paths; 1: the whole run
    annealing_curved: float = 1.0
    # what multiplies the OU noise's sigma (exploration.sigma_scale, where unset)
    exploration_scale: float = 1.0

    def env_values(self) -> dict[str, float]:
        """The `env.*` keys of the task."""
        learner = ("gamma", "iterations", "iterations_curved", "annealing_curved", "exploration_scale")
        return {k: v for k, v in asdict(self).items() if k not in learner}

    def budget(self, path: PathConfig) -> int:
        """The training budget on `path`'s kind, in iterations of one episode per ship."""
        return self.iterations_curved if path.turn_radius > 0 else self.iterations

    def annealing_share(self, path: PathConfig) -> float:
        """The share of the run's frames over which the exploration noise anneals on `path`'s kind."""
        return self.annealing_curved if path.turn_radius > 0 else 1.0


MARINER_GAMMA = 0.99  # the paper's discount (Martinsen & Lekkas 2018), agent.gamma's default


def _in_own_units(name: str, start_heading_error_max_deg: float) -> VesselTask:
    """The Mariner's task with distances in the vessel's lengths, the episode in its Nomoto T, and the
    discount horizon in its T where that is longer than the Mariner's."""
    base, mariner, vessel = EnvConfig(), VESSELS["mariner"], VESSELS[name]
    length, time = vessel.length / mariner.length, vessel.nomoto_T / mariner.nomoto_T
    horizon = 1.0 / (1.0 - MARINER_GAMMA)  # control steps
    return VesselTask(
        start_cross_track_max=round(base.start_cross_track_max * length, 1),
        start_heading_error_max_deg=start_heading_error_max_deg,
        corridor=round(base.corridor * length, 1),
        episode_length=float(round(base.episode_length * time)),
        gamma=round(1.0 - 1.0 / (horizon * max(time, 1.0)), 4),
    )


def _mariners() -> VesselTask:
    base = EnvConfig()
    return VesselTask(base.start_cross_track_max, base.start_heading_error_max_deg, base.corridor, base.episode_length)


VESSEL_TASKS: dict[str, VesselTask] = {
    # 18 iterations on curved paths: at 12 two seeds of ten plateaued just below the bar
    "mariner": replace(_mariners(), iterations_curved=18),
    # the Mariner's noise as the same share of its +-10 deg rudder: 10 / 40
    "container": replace(_mariners(), exploration_scale=0.25),
    # 0.62 L = 189.4 m, 3.11 L = 947 m, 9.32 T = 2307 s; 25 deg: its worst start peaks at 526 m (30 deg: 625 m)
    "tanker": replace(_in_own_units("tanker", 25.0), iterations_curved=36, annealing_curved=12 / 36),
}


def check_current_below_ship_speed(env: EnvConfig, current: CurrentConfig, ship_speed: float | None = None) -> None:
    """The current must be slower than the ship's nominal speed (default env.U0, the Mariner's), or no
    heading holds a straight path."""
    speed_name, ship_speed = ("env.U0", env.U0) if ship_speed is None else ("the vessel's nominal speed", ship_speed)
    if current.kind == CurrentKind.none:
        return
    key = {CurrentKind.fixed: "current.speed", CurrentKind.random: "current.speed_max"}.get(
        current.kind, "current.speed_max + current.speed_deviation_max"
    )
    speed = current.highest_speed
    _require(
        speed < ship_speed,
        key,
        f"must be below the ship's speed {speed_name} = {ship_speed:g} m/s (no heading makes good a path in a current "
        "as fast as the ship)",
        speed,
    )
