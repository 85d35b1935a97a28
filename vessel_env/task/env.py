"""Batched, TensorDict-native TorchRL environment: an MSS ship following a path under current.

One rudder command, followed through the env (Martinsen & Lekkas 2018, §3):

    action (B, 1)  commanded rudder angle ui in rad: positive ui turns the ship to starboard (psi
                   increases) on every vessel. Bounded by the action spec to the vessel's limit
                   (Mariner 40 deg, container and tanker 10 deg); the model itself saturates the
                   command and rate-limits the rudder (5, 5, 2.33 deg/s); the tanker gets -ui.
    physics        the vessel's MSS model in a NED current (`vessel_env.task.dynamics`), integrated
                   with RK4 (or Euler) at `env.sub_step`, command held over `env.control_interval`.
    path           switch the active segment (MSS rule) or arc/line piece (curved paths) if due,
                   then y_e, gamma_p, psi_tilde.
    observation    x = [y_e (+ y_ss), y_e_dot, psi_tilde, psi_tilde_dot, u, v] (eqs. 10, 18): u is
                   the surge deviation from the nominal speed, psi_tilde_dot = r on lines; with
                   `env.observe_rudder` the actual rudder angle (command sign) appended, with
                   `env.observe_previous_action` the previous command after it, with
                   `env.observe_yaw_rate` the yaw rate r, with `env.observe_path_preview` the
                   distance to the active piece's end and the next piece's curvature last.
    reward         per control step: the configured tracking term (boundary or Gaussian) plus the
                   rudder-rate penalty; every term is also written under ("reward_terms", name).

All episode state lives in the TensorDict (state keys below), never on `self`:
    ("ship", name)                 the vessel's state in MSS layout, units and signs (`env.ship_keys`;
                                   the Mariner's u|v|r|x|y|psi|delta with delta = -ui at rest, see
                                   `vessel_env.ships`)
    ("current", V_c|beta_c)        current speed (m/s) and direction it flows towards (rad); with a
                                   drifting current (current=gauss_markov) its samples at this step, and
                                   ("current", V_c_next|beta_c_next|V_c_mean|beta_c_mean) the next
                                   samples and the ship's mean (`vessel_env.task.currents`)
    ("wind", V_w|beta_w)           with a wind (wind=constant|gusty): its speed (m/s) and the direction
                                   it blows towards (rad), drawn per ship at each reset; with gusts its
                                   samples at this step, and ("wind", V_w_next|beta_w_next|V_w_mean|
                                   beta_w_mean) the next samples and the ship's mean
    waypoints (B, N, 2), wp_index  each ship's path and active segment (or piece)
    path_pieces (B, P, 5)          curved paths only: the lines and arcs (`vessel_env.task.path`)
    t                              simulation time (s) since reset
    y_ss                           SSE integrator state (m); stays 0 when SSE is off
    delta_c                        the last rudder command (rad); carried state when the observation or
                                   the rudder-rate penalty uses it (env.observe_previous_action,
                                   reward.rudder_rate_on=command), at a start the actual rudder angle
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping
from functools import partial

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from vessel_env.compiling import INDUCTOR_OPTIONS, compile_or_eager
from vessel_env.ships.rao import SeaTables, vessel_table
from vessel_env.task.config import (
    CurrentConfig,
    CurrentKind,
    EnvConfig,
    PathKind,
    RewardConfig,
    SSEConfig,
    VesselConfig,
    WavesConfig,
    WindConfig,
    WindKind,
    check_current_below_ship_speed,
)
from vessel_env.task.control_step import (
    REWARD_TERMS,
    CurrentDrift,
    DriftParams,
    Sea,
    StepParams,
    WaveParams,
    WindGust,
    control_step,
    observe,
    path_preview,
    sensed,
)
from vessel_env.task.currents import gauss_markov_step
from vessel_env.task.dynamics import STATE_TYPES, ShipState, current_ned
from vessel_env.task.path import PathErrors, fillet_pieces, path_errors, piece_errors, segment_lengths, wrap_to_pi
from vessel_env.task.waves import jonswap

OBSERVATION_NAMES = ("y_e", "y_e_dot", "psi_tilde", "psi_tilde_dot", "u", "v")
# the 7th observation entry with env.observe_rudder: the actual rudder angle, positive as the command
RUDDER_OBSERVATION = "rudder"
# then with env.observe_previous_action: the previous rudder command (rad)
PREVIOUS_ACTION_OBSERVATION = "previous_action"
# then with env.observe_yaw_rate: the ship's yaw rate r (rad/s)
YAW_RATE_OBSERVATION = "yaw_rate"
# then with env.observe_path_preview: the distance (m) along the path to the end of the active segment or
# piece, and the next piece's curvature (1/m, > 0 turning to starboard; 0 after a line's last piece and
# on straight-line paths, whose corners have no arc)
PIECE_REMAINING_OBSERVATION = "piece_remaining"
NEXT_CURVATURE_OBSERVATION = "next_curvature"
# the optional entries after eq. 10's six, in their order: (EnvConfig flag, the entries it adds)
OPTIONAL_OBSERVATIONS = (
    ("observe_rudder", (RUDDER_OBSERVATION,)),
    ("observe_previous_action", (PREVIOUS_ACTION_OBSERVATION,)),
    ("observe_yaw_rate", (YAW_RATE_OBSERVATION,)),
    ("observe_path_preview", (PIECE_REMAINING_OBSERVATION, NEXT_CURVATURE_OBSERVATION)),
)


def observed_extras(env) -> tuple[str, ...]:
    """The optional observation entries that `env` turns on, in order. `env` is an EnvConfig, the
    composed config's `env` node, or a saved run's `env` dict (a flag it lacks is off)."""
    flags = env if isinstance(env, Mapping) else vars(env)
    return tuple(name for flag, names in OPTIONAL_OBSERVATIONS if flags.get(flag, False) for name in names)


def observation_names(env) -> tuple[str, ...]:
    """The observation's entries, in order (`observed_extras` for `env`)."""
    return OBSERVATION_NAMES + observed_extras(env)


CURRENT_KEYS = (("current", "V_c"), ("current", "beta_c"))
# a drifting current's carried state after V_c, beta_c (`control_step.CurrentDrift` without its noise)
DRIFT_KEYS = (("current", "V_c_next"), ("current", "beta_c_next"), ("current", "V_c_mean"), ("current", "beta_c_mean"))
WIND_KEYS = (("wind", "V_w"), ("wind", "beta_w"))
GUST_KEYS = (("wind", "V_w_next"), ("wind", "beta_w_next"), ("wind", "V_w_mean"), ("wind", "beta_w_mean"))
# a sea (waves=jonswap): each ship's significant wave height (m), peak period (s) and the direction its
# waves travel towards (rad), then its components' amplitudes and phases (B, N)
WAVE_KEYS = (("waves", "Hs"), ("waves", "T_p"), ("waves", "beta_wave"))
SEA_KEYS = (("waves", "amplitude"), ("waves", "phase"))
# in a sea, what the ship measures of its path (with the wave-frequency motion): what the observation
# is made of and what LOS reads; y_e, psi_tilde and gamma_p at the top level stay the low-frequency ones
MEASURED_KEYS = (("measured", "y_e"), ("measured", "psi_tilde"), ("measured", "gamma_p"), ("measured", "r"))
PIECES_KEY = "path_pieces"  # (B, P, 5) on curved paths: the chain of lines and arcs (vessel_env.task.path)


@functools.cache
def compiled_control_step(params: StepParams) -> Callable:
    """`control_step` for these constants, compiled once per process and shared by every env with them.

    The training env's collector and the evaluation env then run one compiled graph. Its
    `while_loop` is named cacheable in INDUCTOR_OPTIONS, so a later process loads it from
    Inductor's on-disk cache (~4 s) instead of compiling it again (~11 s warm otherwise).
    """
    return compile_or_eager(
        partial(control_step, params), "the env's control step", dynamic=False, options=INDUCTOR_OPTIONS
    )


class ShipPathEnv(EnvBase):
    """`num_envs` ships of one MSS vessel (the Mariner by default), each following its own path in its own current.

    Args:
        env, reward, current, sse, wind: the task's typed configuration (`vessel_env.task.config`).
        vessel: which MSS ship (mariner | container | tanker) and its operating point. The ship's
            state keys are ("ship", name) for the model's MSS state names (`env.ship_keys`).
        device: where the ships are simulated.
        seed: seed of the env's single `torch.Generator` (start states, paths, currents).

    `reset(td, set_state=True)` starts the ships from the explicit scenario in `td` (any of the
    keys in `env.scenario_keys`, for instance built with `scenario(...)`); keys not given are drawn.
    """

    batch_locked = True
    _supports_set_state = True

    def __init__(
        self,
        env: EnvConfig | None = None,
        reward: RewardConfig | None = None,
        current: CurrentConfig | None = None,
        sse: SSEConfig | None = None,
        *,
        vessel: VesselConfig | None = None,
        wind: WindConfig | None = None,
        waves: WavesConfig | None = None,
        device: str | torch.device = "cpu",
        seed: int = 0,
    ) -> None:
        self.env_cfg = env if env is not None else EnvConfig()
        self.reward_cfg = reward if reward is not None else RewardConfig()
        self.current_cfg = current if current is not None else CurrentConfig()
        self.sse_cfg = sse if sse is not None else SSEConfig()
        self.vessel_cfg = vessel if vessel is not None else VesselConfig()
        self.wind_cfg = wind if wind is not None else WindConfig()
        self.waves_cfg = waves if waves is not None else WavesConfig()
        for name, cfg, cls in (
            ("env", self.env_cfg, EnvConfig),
            ("reward", self.reward_cfg, RewardConfig),
            ("current", self.current_cfg, CurrentConfig),
            ("sse", self.sse_cfg, SSEConfig),
            ("vessel", self.vessel_cfg, VesselConfig),
            ("wind", self.wind_cfg, WindConfig),
            ("waves", self.waves_cfg, WavesConfig),
        ):
            if not isinstance(cfg, cls):
                raise TypeError(f"{name} must be a {cls.__name__}, got {type(cfg).__name__}")
        self.vessel = self.vessel_cfg.model
        self.nominal_speed = self.vessel_cfg.nominal_speed(self.env_cfg.U0)  # m/s, through the water
        mariner = self.vessel.name == "mariner"
        check_current_below_ship_speed(self.env_cfg, self.current_cfg, None if mariner else self.nominal_speed)
        super().__init__(device=device, batch_size=torch.Size([self.env_cfg.num_envs]))
        self.dtype = getattr(torch, self.env_cfg.dtype.value)
        self.state_type = STATE_TYPES[self.vessel.name]
        self.ship_keys = tuple(("ship", name) for name in self.state_type._fields)
        path = self.env_cfg.path
        self.curved = path.curved
        if path.kind == PathKind.waypoints:
            self._fixed_waypoints = torch.tensor(path.waypoints, dtype=self.dtype, device=self.device)
        else:
            self._fixed_waypoints = None
        if path.kind == PathKind.random_waypoints:
            self.n_waypoints = path.legs + 1
        else:
            self.n_waypoints = 2 if self._fixed_waypoints is None else self._fixed_waypoints.shape[0]
        self.n_pieces = 2 * self.n_waypoints - 3
        self.blows = self.wind_cfg.kind != WindKind.none
        self.gusts = self.wind_cfg.kind == WindKind.gusty
        self.wind_keys = (*WIND_KEYS, *(GUST_KEYS if self.gusts else ())) if self.blows else ()
        scenario_wind = WIND_KEYS if self.blows else ()  # a gusty wind's V_w, beta_w set its mean
        self.wavy = self.waves_cfg.on
        if self.wavy:
            self._make_sea()
        self.wave_keys = (*WAVE_KEYS, *SEA_KEYS) if self.wavy else ()
        scenario_waves = (*WAVE_KEYS, SEA_KEYS[1]) if self.wavy else ()  # the phases too; amplitudes follow Hs, T_p
        self.scenario_keys = (
            *self.ship_keys,
            *CURRENT_KEYS,
            *scenario_wind,
            *scenario_waves,
            "waypoints",
            "wp_index",
        )
        # the state a control step reads, in `control_step`'s argument order (the collector's too)
        geometry = PIECES_KEY if self.curved else "waypoints"
        self.step_state_keys = (*self.ship_keys, *CURRENT_KEYS, geometry, "wp_index", "t", "y_ss")
        params = self._control_step_params = self._step_params()
        if params.carries_command:
            self.step_state_keys += ("delta_c",)
        self.drifts = params.drift is not None
        self.current_keys = CURRENT_KEYS + (DRIFT_KEYS if self.drifts else ())
        if self.drifts:
            self.step_state_keys += DRIFT_KEYS
        self.step_state_keys += self.wind_keys
        if self.wavy:  # in `Sea`'s order
            self.step_state_keys += (SEA_KEYS[0], WAVE_KEYS[2], SEA_KEYS[1])
        self._control_step = compiled_control_step(params) if self.env_cfg.compile else partial(control_step, params)
        self._make_spec()
        self.set_seed(seed)

    def _step_params(self) -> StepParams:
        cfg, rc, sse = self.env_cfg, self.reward_cfg, self.sse_cfg
        return StepParams(
            U0=cfg.U0,
            integrator=cfg.integrator.value,
            sub_step=cfg.sub_step,
            substeps=cfg.substeps,
            control_interval=cfg.control_interval,
            switch_radius=cfg.path.switch_radius,
            n_waypoints=self.n_waypoints,
            reward_kind=rc.kind.value,
            b=rc.b,
            a=rc.a,
            sigma=rc.sigma,
            c_delta_dot=rc.c_delta_dot,
            sse_enabled=sse.enabled,
            k_i=sse.k_i,
            sse_limit=sse.limit,
            sse_band=sse.band,
            sse_rate_band=sse.rate_band,
            sse_reset_on_switch=sse.reset_on_switch,
            corridor=cfg.corridor,
            episode_length=cfg.episode_length,
            observe_rudder=cfg.observe_rudder,
            observe_previous_action=cfg.observe_previous_action,
            observe_yaw_rate=cfg.observe_yaw_rate,
            observe_path_preview=cfg.observe_path_preview,
            rudder_rate_on=rc.rudder_rate_on.value,
            vessel=self.vessel.name,
            shaft_rpm=float(self.vessel_cfg.rpm or 0.0),
            depth=self.vessel_cfg.water_depth,
            U_nominal=0.0 if self.vessel.name == "mariner" else self.nominal_speed,
            curved=self.curved,
            n_pieces=self.n_pieces if self.curved else 0,
            drift=self._drift_params(),
            gust=self._gust_params(),
            waves=WaveParams(self._sea_table.g, self.waves_cfg.drift, self.waves_cfg.wave_frequency_motion)
            if self.wavy
            else None,
        )

    def _make_sea(self) -> None:
        """The sea's components: one frequency drawn uniformly in each of `components` equal bins (from
        `frequency_seed`, the same in every env of that config), and the vessel's RAO table read at them."""
        w = self.waves_cfg
        edges = torch.linspace(w.frequency_min, w.frequency_max, w.components + 1, dtype=torch.float64)
        u = torch.rand(w.components, generator=torch.Generator().manual_seed(w.frequency_seed), dtype=torch.float64)
        omega = edges[:-1] + u * (edges[1:] - edges[:-1])
        self._sea_table = vessel_table(self.vessel.name)
        real = {"dtype": self.dtype, "device": self.device}
        self.sea_omega = omega.to(**real)
        self.sea_tables = SeaTables.at(self._sea_table, self.sea_omega)

    def _sea(self, amplitude, beta_wave, phase) -> Sea:
        return Sea(amplitude, beta_wave, phase, self.sea_omega, self.sea_tables)

    def sea_amplitudes(self, Hs: torch.Tensor, T_p: torch.Tensor) -> torch.Tensor:
        """The components' amplitudes a_k = sqrt(2 int_bin S dw) (B, N), m, of JONSWAP seas of significant
        wave heights Hs and peak periods T_p (B,): each component carries its bin's energy (the
        integral by the midpoint rule on 16 points a bin), so that sum a_k^2 / 2 is the band's variance
        wherever in its bin the component's frequency lies."""
        w = self.waves_cfg
        fine = 16
        edges = torch.linspace(w.frequency_min, w.frequency_max, w.components * fine + 1, dtype=torch.float64)
        mid = ((edges[:-1] + edges[1:]) / 2).to(dtype=self.dtype, device=self.device)
        w0 = (2 * math.pi / T_p).unsqueeze(-1)
        S = jonswap(mid, Hs.unsqueeze(-1), w0, w.gamma) * (edges[1] - edges[0]).item()
        return torch.sqrt(2 * S.reshape(*S.shape[:-1], w.components, fine).sum(-1))

    def _gust_params(self) -> DriftParams | None:
        w = self.wind_cfg
        if w.kind != WindKind.gusty:
            return None
        T, sigma, sigma_deg = w.gust_time_constant, w.gust_speed_diffusion, w.gust_direction_diffusion_deg
        return _drift_params(T, T, sigma, sigma_deg, w.gust_speed_deviation_max, w.gust_direction_deviation_max_deg)

    def _drift_params(self) -> DriftParams | None:
        c = self.current_cfg
        if not c.drifts:
            return None
        return _drift_params(
            c.speed_time_constant,
            c.direction_time_constant,
            c.speed_diffusion,
            c.direction_diffusion_deg,
            c.speed_deviation_max,
            c.direction_deviation_max_deg,
        )

    def current_noise(self) -> torch.Tensor | None:
        """The standard normal draws (B, 2) of a drifting current's next samples (speed, direction),
        from the env's generator; None when the current is stationary. One call per step, in order."""
        if not self.drifts:
            return None
        return torch.randn((*self.batch_size, 2), generator=self.rng, device=self.device, dtype=self.dtype)

    def gust_noise(self) -> torch.Tensor | None:
        """The standard normal draws (B, 2) of a gusty wind's next samples (speed, direction), from the
        env's generator after the current's; None without gusts. One call per step, in order."""
        if not self.gusts:
            return None
        return torch.randn((*self.batch_size, 2), generator=self.rng, device=self.device, dtype=self.dtype)

    # --- specs -------------------------------------------------------------------------------
    def _make_spec(self) -> None:
        B, N = self.batch_size, self.n_waypoints
        real = {"dtype": self.dtype, "device": self.device}

        def scalar() -> Unbounded:
            return Unbounded(shape=B, **real)

        last_index = self.n_pieces - 1 if self.curved else N - 2
        state = Composite(
            ship=Composite({name: scalar() for name in self.state_type._fields}, shape=B),
            current=Composite({k[-1]: scalar() for k in self.current_keys}, shape=B),
            **({"wind": Composite({k[-1]: scalar() for k in self.wind_keys}, shape=B)} if self.blows else {}),
            **({"waves": self._waves_spec()} if self.wavy else {}),
            waypoints=Unbounded(shape=(*B, N, 2), **real),
            wp_index=Bounded(low=0, high=last_index, shape=B, dtype=torch.int64, device=self.device),
            t=scalar(),
            y_ss=scalar(),
            shape=B,
        )
        if self.curved:
            state[PIECES_KEY] = Unbounded(shape=(*B, self.n_pieces, 5), **real)
        if self._control_step_params.carries_command:
            state["delta_c"] = scalar()
        observation = state.clone()
        n_obs = len(observation_names(self.env_cfg))
        observation["observation"] = Unbounded(shape=(*B, n_obs), **real)
        carried = self._control_step_params.carries_command  # delta_c is then in the state already
        for name in ("y_e", "psi_tilde", "gamma_p", *(() if carried else ("delta_c",))):
            observation[name] = scalar()
        observation["reward_terms"] = Composite({name: scalar() for name in REWARD_TERMS}, shape=B)
        if self.wavy:
            observation["measured"] = Composite({k[-1]: scalar() for k in MEASURED_KEYS}, shape=B)
        # NaN or inf in the state or the observation (shown as 0 there; the episode terminates)
        observation["non_finite"] = Categorical(2, shape=(*B, 1), dtype=torch.bool, device=self.device)
        self.observation_spec = observation
        self.state_spec = state
        delta_max = self.vessel.delta_max
        self.action_spec = Bounded(low=-delta_max, high=delta_max, shape=(*B, 1), **real)
        self.reward_spec = Unbounded(shape=(*B, 1), **real)
        self.done_spec = Composite(
            {
                k: Categorical(2, shape=(*B, 1), dtype=torch.bool, device=self.device)
                for k in ("done", "terminated", "truncated")
            },
            shape=B,
        )

    def _waves_spec(self) -> Composite:
        B, n = self.batch_size, self.waves_cfg.components
        real = {"dtype": self.dtype, "device": self.device}
        spec = {k[-1]: Unbounded(shape=B, **real) for k in WAVE_KEYS}
        spec.update({k[-1]: Unbounded(shape=(*B, n), **real) for k in SEA_KEYS})
        return Composite(spec, shape=B)

    def _set_seed(self, seed: int | None) -> None:
        self.rng = torch.Generator(device=self.device)
        self.rng.manual_seed(int(seed) if seed is not None else 0)

    # --- reset -------------------------------------------------------------------------------
    def _uniform(self, low: float, high: float) -> torch.Tensor:
        u = torch.rand(self.batch_size, generator=self.rng, device=self.device, dtype=self.dtype)
        return low + (high - low) * u

    def _draw_scenario(self) -> dict:
        """A random start near each ship's path, its path, and its current (all rows)."""
        cfg, B = self.env_cfg, self.batch_size
        if cfg.path.kind == PathKind.random_waypoints:
            waypoints = self._random_waypoints()
        elif self._fixed_waypoints is None:
            gamma = self._uniform(-math.pi, math.pi)
            end = cfg.path.length * torch.stack([torch.cos(gamma), torch.sin(gamma)], -1)
            waypoints = torch.stack([torch.zeros_like(end), end], dim=-2)
        else:
            waypoints = self._fixed_waypoints.expand(*B, -1, -1).clone()
        p0, p1 = waypoints[:, 0], waypoints[:, 1]
        gamma0 = torch.atan2(p1[:, 1] - p0[:, 1], p1[:, 0] - p0[:, 0])
        y_e0 = self._uniform(-cfg.start_cross_track_max, cfg.start_cross_track_max)
        psi_err = self._uniform(-1.0, 1.0) * math.radians(cfg.start_heading_error_max_deg)
        zero = torch.zeros(B, dtype=self.dtype, device=self.device)
        ship = {name: zero.clone() for name in self.state_type._fields}
        ship.update(x=p0[:, 0] - y_e0 * torch.sin(gamma0), y=p0[:, 1] + y_e0 * torch.cos(gamma0), psi=gamma0 + psi_err)
        if "n" in ship:  # the shaft turns at the speed it is held at
            ship["n"] = zero + self.vessel_cfg.rpm
        cur = self.current_cfg
        if cur.kind in (CurrentKind.random, CurrentKind.gauss_markov):
            V_c, beta_c = self._uniform(cur.speed_min, cur.speed_max), self._uniform(-math.pi, math.pi)
        elif cur.kind == CurrentKind.fixed:
            V_c, beta_c = zero + cur.speed, zero + math.radians(cur.direction_deg)
        else:
            V_c, beta_c = zero.clone(), zero.clone()
        out = {("ship", name): value for name, value in ship.items()}
        out.update({("current", "V_c"): V_c, ("current", "beta_c"): beta_c, "waypoints": waypoints})
        if self.blows:
            wind = self.wind_cfg
            spread = math.radians(wind.direction_spread_deg)
            out["wind", "V_w"] = self._uniform(wind.speed_min, wind.speed_max)
            out["wind", "beta_w"] = math.radians(wind.direction_deg) + self._uniform(-spread, spread)
        if self.wavy:
            waves = self.waves_cfg
            spread = math.radians(waves.direction_spread_deg)
            out["waves", "Hs"] = self._uniform(waves.Hs_min, waves.Hs_max)
            out["waves", "T_p"] = self._uniform(waves.peak_period_min, waves.peak_period_max)
            out["waves", "beta_wave"] = math.radians(waves.direction_deg) + self._uniform(-spread, spread)
            shape = (*B, waves.components)
            u = torch.rand(shape, generator=self.rng, device=self.device, dtype=self.dtype)
            out["waves", "phase"] = 2 * math.pi * u
        out["wp_index"] = torch.zeros(B, dtype=torch.int64, device=self.device)
        return out

    def _random_waypoints(self) -> torch.Tensor:
        """(B, legs + 1, 2) waypoints from the origin: a random first bearing, then each leg turning by
        a random angle in +-[turn_deg_min, turn_deg_max], each leg's length drawn in its range."""
        path, B = self.env_cfg.path, self.batch_size
        gamma = self._uniform(-math.pi, math.pi)
        points = [torch.zeros((*B, 2), dtype=self.dtype, device=self.device)]
        for leg in range(path.legs):
            if leg > 0:
                turn = self._uniform(math.radians(path.turn_deg_min), math.radians(path.turn_deg_max))
                gamma = gamma + torch.where(self._uniform(-1.0, 1.0) < 0, -turn, turn)
            length = self._uniform(path.leg_length_min, path.leg_length_max)
            points.append(points[-1] + length.unsqueeze(-1) * torch.stack([torch.cos(gamma), torch.sin(gamma)], -1))
        return torch.stack(points, dim=-2)

    def _reset(self, tensordict: TensorDictBase | None, **kwargs) -> TensorDictBase:
        set_state = bool(kwargs.get("set_state"))
        state = self._draw_scenario()
        given = set()
        if tensordict is not None and set_state:
            given = {key for key in self.scenario_keys if key in tensordict.keys(include_nested=True)}
            for key in given:
                state[key] = self._checked_scenario_value(key, tensordict.get(key))
        if self.drifts:  # the drift starts at the mean: V_c, beta_c drawn or given
            self._start_drift(state)
        if self.gusts:  # and the gusts at the wind's mean
            self._start_gusts(state)
        if self.wavy:  # the sea of the drawn or given Hs and T_p
            state["waves", "amplitude"] = self.sea_amplitudes(state["waves", "Hs"], state["waves", "T_p"])
        # a start not given explicitly moves steadily through the water at U0 (nu_r = 0), so over
        # ground it carries the current's velocity in BODY axes
        current_north, current_east = current_ned(*(state[k] for k in CURRENT_KEYS))
        c, s = torch.cos(state["ship", "psi"]), torch.sin(state["ship", "psi"])
        if ("ship", "u") not in given:
            state["ship", "u"] = c * current_north + s * current_east
            if self.vessel.absolute_surge:
                state["ship", "u"] = state["ship", "u"] + self.nominal_speed
        if ("ship", "v") not in given:
            state["ship", "v"] = -s * current_north + c * current_east
        if self.curved:
            state[PIECES_KEY] = fillet_pieces(state["waypoints"], self.env_cfg.path.turn_radius)
        reset = None if tensordict is None else tensordict.get("_reset", None)
        if reset is not None and not set_state:
            # partial reset: rows not asked for keep their state when it is given
            mask = reset.reshape(self.batch_size)
            for key, value in state.items():
                old = tensordict.get(key, None)
                if old is not None:
                    m = mask.view(-1, *([1] * (value.ndim - 1)))
                    state[key] = torch.where(m, value, old)
        ship = self.state_type(*(state[k] for k in self.ship_keys))
        waypoints, wp_index = state["waypoints"], state["wp_index"]
        if self.curved:
            errors = piece_errors(ship.x, ship.y, state[PIECES_KEY], wp_index)
        else:
            errors = path_errors(ship.x, ship.y, waypoints, wp_index)
        # state entries are distinct tensors: a compiled step given aliased inputs (one zero tensor as
        # t and y_ss) would be guarded and compiled a second time for the first step of an episode
        zero = torch.zeros(self.batch_size, dtype=self.dtype, device=self.device)
        params = self._control_step_params
        # the command before the first: the rudder as it stands (the command's sign)
        delta_c = self.vessel.rudder_sign * ship.delta + zero if params.carries_command else zero.clone()
        previous = delta_c if params.observe_previous_action else None
        pieces = state[PIECES_KEY] if self.curved else None
        sea = self._sea(*(state[k] for k in self.step_state_keys[-3:])) if self.wavy else None
        seen, seen_errors = sensed(params, ship, errors, sea, pieces if self.curved else waypoints, wp_index)
        preview = path_preview(seen_errors, pieces, wp_index) if params.observe_path_preview else None
        psi_tilde, observation, finite = observe(
            seen,
            seen_errors,
            zero,
            params.U0,
            params.observe_rudder,
            params.vessel,
            params.U_nominal,
            previous,
            params.observe_yaw_rate,
            preview,
        )
        measured = {}
        if self.wavy:
            values = (seen_errors.y_e, psi_tilde, seen_errors.gamma_p, seen.r)
            measured = {"measured": {k[-1]: v for k, v in zip(MEASURED_KEYS, values, strict=True)}}
            psi_tilde = wrap_to_pi(ship.psi - errors.gamma_p)
        done = torch.zeros((*self.batch_size, 1), dtype=torch.bool, device=self.device)
        return self._output(
            ship,
            state,
            waypoints,
            wp_index,
            errors,
            psi_tilde,
            observation,
            t=zero,
            y_ss=zero.clone(),
            delta_c=delta_c,
            reward_terms=dict.fromkeys(REWARD_TERMS, zero),
            non_finite=~finite.unsqueeze(-1),
            **({PIECES_KEY: state[PIECES_KEY]} if self.curved else {}),
            **measured,
            done=done,
            terminated=done.clone(),
            truncated=done.clone(),
        )

    def _start_drift(self, state: dict) -> None:
        """A drifting current's first samples: its mean (V_c, beta_c as drawn or given) and the next."""
        self._start_samples(state, CURRENT_KEYS, DRIFT_KEYS, self._control_step_params.drift, self.current_noise())

    def _start_gusts(self, state: dict) -> None:
        """A gusty wind's first samples: its mean (V_w, beta_w as drawn or given) and the next."""
        self._start_samples(state, WIND_KEYS, GUST_KEYS, self._control_step_params.gust, self.gust_noise())

    def _start_samples(self, state: dict, keys: tuple, drift_keys: tuple, params: DriftParams, noise) -> None:
        """The first samples of a speed and direction pair that drifts (a current, a wind): the keys'
        values are its mean and first samples, and `drift_keys` (next, next, mean, mean) get the rest."""
        V_mean, beta_mean = (state[k] for k in keys)
        speed, direction = params.components(V_mean, beta_mean)
        h = self.env_cfg.control_interval
        state[drift_keys[2]], state[drift_keys[3]] = V_mean, beta_mean.clone()
        state[keys[0]], state[keys[1]] = V_mean.clone(), beta_mean.clone()
        state[drift_keys[0]] = gauss_markov_step(V_mean, speed, h, noise[..., 0])
        state[drift_keys[1]] = gauss_markov_step(beta_mean, direction, h, noise[..., 1])

    def _checked_scenario_value(self, key, value: torch.Tensor) -> torch.Tensor:
        """`value` for scenario `key` on the env's device and dtype, or a ValueError naming the key,
        the offending value and what is allowed (for `reset(td, set_state=True)` and `scenario`)."""
        expected = self.state_spec[key]
        if tuple(value.shape) != tuple(expected.shape):
            raise ValueError(f"scenario {key!r} must have shape {tuple(expected.shape)}, got {tuple(value.shape)}")
        value = value.to(device=self.device, dtype=expected.dtype)
        if key == "wp_index":
            last = expected.space.high.max().item()
            _refuse_outside(key, value, (value < 0) | (value > last), f"0..{last} (the path's {self._pieces_name})")
            return value
        _refuse_outside(key, value, ~torch.isfinite(value), "finite values")
        if key == ("current", "V_c"):
            _refuse_outside(key, value, value < 0, "[0, inf) m/s (beta_c gives the direction)")
        if key == ("wind", "V_w"):
            _refuse_outside(key, value, value < 0, "[0, inf) m/s (beta_w gives the direction)")
        if key == ("waves", "Hs"):
            _refuse_outside(key, value, value < 0, "[0, inf) m")
        if key == ("waves", "T_p"):
            _refuse_outside(key, value, value <= 0, "(0, inf) s")
        if key == "waypoints":
            self._check_waypoints(value)
        return value

    @property
    def _pieces_name(self) -> str:
        return f"{self.n_pieces} lines and arcs" if self.curved else f"{self.n_waypoints - 1} segment(s)"

    def _check_waypoints(self, waypoints: torch.Tensor) -> None:
        radius = self.env_cfg.path.switch_radius
        same = ~(waypoints[:, 1:] != waypoints[:, :1]).any(-1).any(-1)
        if bool(same.any()):
            rows = same.nonzero().flatten().tolist()
            point = tuple(waypoints[rows[0], 0].tolist())
            raise ValueError(
                f"scenario 'waypoints' of ships {rows[:10]} are all the point {point}: a path needs at least 2 "
                "distinct points"
            )
        if self.curved:
            turn_radius = self.env_cfg.path.turn_radius
            if (fillet_pieces(waypoints, turn_radius)[..., 4] < -1e-6).any():
                raise ValueError(
                    f"scenario waypoints: a leg is too short for arcs of path.turn_radius = {turn_radius} m"
                )
        elif (segment_lengths(waypoints) < radius).any():
            raise ValueError(f"scenario waypoints: a segment is shorter than path.switch_radius = {radius} m")

    def scenario(self, **values: float | torch.Tensor) -> TensorDict:
        """Explicit initial conditions for `reset(td, set_state=True)`, broadcast to all ships.

        Keys: u, v, r, x, y, psi, delta (ship state, see `ShipState`; u and v are over ground),
        V_c, beta_c (current), V_w, beta_w (wind, where one blows), Hs, T_p, beta_wave, phase (in a sea:
        the significant wave height m, the peak period s, the direction the waves travel towards rad and
        the components' phases rad, (components,) or (B, components)), waypoints ((N, 2) or (B, N, 2), m)
        and wp_index. Omitted keys are drawn at random, except u and v, which default to moving steadily
        through the water at U0.
        """
        td = TensorDict(batch_size=self.batch_size, device=self.device)
        names = {
            **{k[-1]: k for k in self.ship_keys},
            **{k[-1]: k for k in CURRENT_KEYS},
            **{k[-1]: k for k in (WIND_KEYS if self.blows else ())},
            **{k[-1]: k for k in ((*WAVE_KEYS, SEA_KEYS[1]) if self.wavy else ())},
            "waypoints": "waypoints",
            "wp_index": "wp_index",
        }
        for name, value in values.items():
            if name not in names:
                raise KeyError(f"unknown scenario key {name!r}; expected one of {sorted(names)}")
            spec = self.state_spec[names[name]]
            value = torch.as_tensor(value, dtype=spec.dtype, device=self.device)
            per_ship = tuple(spec.shape[1:])
            if tuple(value.shape) not in (per_ship, tuple(spec.shape)) and value.ndim > len(per_ship):
                raise ValueError(
                    f"scenario {name} must have shape {per_ship} or {tuple(spec.shape)}, got {tuple(value.shape)}"
                )
            try:
                value = value.expand(spec.shape).clone()
            except RuntimeError:
                raise ValueError(
                    f"scenario {name} must have shape {per_ship} or {tuple(spec.shape)}, got {tuple(value.shape)}"
                ) from None
            td.set(names[name], self._checked_scenario_value(names[name], value))
        return td

    # --- step --------------------------------------------------------------------------------
    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = self._checked_action(tensordict.get("action"))
        ui = action.squeeze(-1)
        ship0 = self.state_type(*(tensordict.get(k, None) for k in self.ship_keys))
        if ship0.x is None:
            raise RuntimeError("step() needs the ships' state that reset() returns: call reset() before step()")
        V_c, beta_c = (tensordict.get(k) for k in CURRENT_KEYS)
        waypoints = tensordict.get("waypoints")
        geometry = tensordict.get(PIECES_KEY) if self.curved else waypoints
        previous = tensordict.get("delta_c") if self._control_step_params.carries_command else None
        drift = None
        if self.drifts:
            drift = CurrentDrift(*(tensordict.get(k) for k in DRIFT_KEYS), self.current_noise())
        sea = self._sea(*(tensordict.get(k) for k in self.step_state_keys[-3:])) if self.wavy else None
        step = self._control_step(
            ship0,
            ui,
            V_c,
            beta_c,
            geometry,
            tensordict.get("wp_index"),
            tensordict.get("t"),
            tensordict.get("y_ss"),
            previous,
            drift,
            self._wind_argument(tensordict),
            sea,
        )
        terminated, truncated = step.terminated.bool().unsqueeze(-1), step.truncated.bool().unsqueeze(-1)
        current = {k: tensordict.get(k) for k in (*self.current_keys, *self.wind_keys, *self.wave_keys)}
        if step.current is not None:
            current.update(zip((*CURRENT_KEYS, *DRIFT_KEYS[:2]), step.current, strict=True))
        if step.wind is not None:
            current.update(zip((*WIND_KEYS, *GUST_KEYS[:2]), step.wind, strict=True))
        measured = {}
        if self.wavy:
            current["waves", "phase"] = step.wave_phase
            measured = {"measured": {k[-1]: v for k, v in zip(MEASURED_KEYS, step.measured, strict=True)}}
        return self._output(
            step.ship,
            current,
            waypoints,
            step.wp_index,
            step.errors,
            step.psi_tilde,
            step.observation,
            t=step.t,
            y_ss=step.y_ss,
            delta_c=ui,
            reward_terms=dict(zip(REWARD_TERMS, step.reward_terms, strict=True)),
            reward=step.reward.unsqueeze(-1),
            non_finite=step.non_finite.bool().unsqueeze(-1),
            **({PIECES_KEY: geometry} if self.curved else {}),
            **measured,
            terminated=terminated,
            truncated=truncated,
            done=terminated | truncated,
        )

    def _wind_argument(self, tensordict: TensorDictBase) -> tuple | WindGust | None:
        """The control step's `wind`: None in calm air, (V_w, beta_w), or a gusty wind's WindGust."""
        if not self.blows:
            return None
        if not self.gusts:
            return tuple(tensordict.get(k) for k in WIND_KEYS)
        return WindGust(*(tensordict.get(k) for k in (*WIND_KEYS, *GUST_KEYS)), self.gust_noise())

    def _checked_action(self, action: torch.Tensor | None) -> torch.Tensor:
        expected = (*self.batch_size, 1)
        if action is None:
            raise KeyError("the input tensordict has no 'action' entry")
        if tuple(action.shape) != expected:
            raise ValueError(f"action must have shape {expected} (commanded rudder, rad), got {tuple(action.shape)}")
        if action.dtype != self.dtype:
            raise TypeError(f"action must have dtype {self.dtype}, got {action.dtype}")
        if self.env_cfg.validate_actions and not torch.isfinite(action).all():
            rows = (~torch.isfinite(action)).squeeze(-1).nonzero().flatten().tolist()
            raise ValueError(f"action contains NaN or inf (rows {rows[:10]})")
        return action

    def _output(
        self,
        ship: ShipState,
        state: dict,
        waypoints,
        wp_index,
        errors: PathErrors,
        psi_tilde,
        observation,
        *,
        t,
        y_ss,
        delta_c,
        **entries,
    ) -> TensorDict:
        """The observation, the carried state and `entries`, as one TensorDict (for reset and step).

        Built in one constructor from nested dicts: one nested TensorDict per group cost ~2.5x more
        (~130 us per step at 16 ships, a tenth of a collection step).
        """
        return TensorDict(
            {
                "ship": ship._asdict(),
                "current": {k[-1]: state[k] for k in self.current_keys},
                **({"wind": {k[-1]: state[k] for k in self.wind_keys}} if self.blows else {}),
                **({"waves": {k[-1]: state[k] for k in self.wave_keys}} if self.wavy else {}),
                "waypoints": waypoints,
                "wp_index": wp_index,
                "t": t,
                "y_ss": y_ss,
                "observation": observation,
                "y_e": errors.y_e,
                "psi_tilde": psi_tilde,
                "gamma_p": errors.gamma_p,
                "delta_c": delta_c,
                **entries,
            },
            batch_size=self.batch_size,
            device=self.device,
        )


def _drift_params(
    T_speed: float,
    T_direction: float,
    sigma_speed: float,
    sigma_direction_deg: float,
    dV_max: float,
    dbeta_max_deg: float,
) -> DriftParams:
    """DriftParams from a config's values (the direction's in degrees)."""
    return DriftParams(
        speed_time_constant=T_speed,
        direction_time_constant=T_direction,
        speed_diffusion=sigma_speed,
        direction_diffusion=math.radians(sigma_direction_deg),
        speed_deviation_max=dV_max,
        direction_deviation_max=math.radians(dbeta_max_deg),
    )


def _refuse_outside(key, value: torch.Tensor, bad: torch.Tensor, allowed: str) -> None:
    """A ValueError naming `key`, its first value where `bad` holds, the rows, and what is allowed."""
    if bool(bad.any()):
        rows = bad.reshape(bad.shape[0], -1).any(-1).nonzero().flatten().tolist()
        first = value[bad.expand_as(value)].flatten()[0].item()
        raise ValueError(f"scenario {key!r} = {first:g} (ships {rows[:10]}) is outside the allowed range: {allowed}")


MarinerPathEnv = ShipPathEnv  # the same class under the name users' code and the gym id use
