"""One control step of the path-following task as a pure tensor function (compilable as one graph).

    ship, ui, current  -> `substeps` integrator sub-steps with the command held (zero-order hold)
                       -> waypoint switching (MSS rule), y_e, gamma_p, psi_tilde at the new position
                       -> SSE integrator, observation (eqs. 10, 18)
                       -> reward terms (§3.3), termination (non-finite state, corridor), truncation

`ShipPathEnv._step` calls `control_step` on the tensors of its input TensorDict and assembles
the output TensorDict around the result, outside the (compiled) graph. Under `torch.compile` the
sub-steps run as a `while_loop` whose body is traced once: unrolled, the ten RK4 sub-steps made a
graph of ~7,000 ops that took ~3 min to compile and ran slower at 16k ships than the loop
(docs/performance.md). Eagerly they are the plain Python loop, so eager results are those of the
sub-step called `substeps` times.

Shapes: every tensor is (B,) per ship, waypoints (B, N, 2), the observation (B, 6) (one more entry
per optional one observed). SI units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import partial
from typing import NamedTuple

import torch
from torch import Tensor
from torch._higher_order_ops.while_loop import while_loop

from vessel_env.ships.rao import SeaTables, drift_loads, encounter_frequency, wave_frequency_motion_parts
from vessel_env.ships.vessels import VESSELS
from vessel_env.task.currents import GaussMarkov, gauss_markov_step, ned_current
from vessel_env.task.dynamics import (
    STATE_TYPES,
    ShipState,
    container_derivatives,
    current_ned,
    ship_derivatives,
    tanker_derivatives,
    wind_loads_on,
)
from vessel_env.task.integrators import INTEGRATORS
from vessel_env.task.path import (
    PIECE_FIELDS,
    PathErrors,
    next_piece_index,
    next_wp_index,
    path_errors,
    piece_at,
    piece_errors,
    wrap_to_pi,
)
from vessel_env.task.rewards import boundary_reward, gaussian_reward, rudder_rate_penalty
from vessel_env.task.sse import integrate_steady_state_error

REWARD_TERMS = ("boundary", "gaussian", "rudder_rate")


@dataclass(frozen=True)
class DriftParams:
    """The Gauss-Markov constants of a drifting speed and direction pair, a current's or a gusty wind's
    (`CurrentConfig`, `WindConfig.gust_*`), in SI and radians."""

    speed_time_constant: float  # s
    direction_time_constant: float  # s
    speed_diffusion: float  # (m/s)/sqrt(s)
    direction_diffusion: float  # rad/sqrt(s)
    speed_deviation_max: float  # m/s
    direction_deviation_max: float  # rad

    def components(self, V_mean: Tensor, beta_mean: Tensor) -> tuple[GaussMarkov, GaussMarkov]:
        """The speed's and the direction's Gauss-Markov constants about each ship's mean."""
        speed = GaussMarkov(
            V_mean,
            self.speed_time_constant,
            self.speed_diffusion,
            (V_mean - self.speed_deviation_max).clamp_min(0.0),
            V_mean + self.speed_deviation_max,
        )
        direction = GaussMarkov(
            beta_mean,
            self.direction_time_constant,
            self.direction_diffusion,
            beta_mean - self.direction_deviation_max,
            beta_mean + self.direction_deviation_max,
        )
        return speed, direction


class CurrentDrift(NamedTuple):
    """A drifting current's carried state, each (B,): the next samples of its speed (m/s) and direction
    (rad) (the current samples are V_c, beta_c), each ship's mean, and the next step's draws (B, 2)."""

    V_c_next: Tensor
    beta_c_next: Tensor
    V_c_mean: Tensor
    beta_c_mean: Tensor
    noise: Tensor


class WindGust(NamedTuple):
    """A gusty wind's carried state, each (B,): its samples at the step's start (V_w m/s, beta_w rad), the
    next ones, each ship's mean, and the next step's draws (B, 2)."""

    V_w: Tensor
    beta_w: Tensor
    V_w_next: Tensor
    beta_w_next: Tensor
    V_w_mean: Tensor
    beta_w_mean: Tensor
    noise: Tensor


class Sea(NamedTuple):
    """A long-crested sea's carried state per ship and the env's constants of its components
    (`vessel_env.ships.rao`): amplitudes a_k (B, N) m, the direction the waves travel towards (B,) rad,
    the components' phases theta_k (B, N) rad, their frequencies (N,) rad/s and the hull's tables read
    at them."""

    amplitude: Tensor
    beta_wave: Tensor
    phase: Tensor
    omega: Tensor
    tables: SeaTables


@dataclass(frozen=True)
class WaveParams:
    """What a sea does in a control step: its drift loads act on the ship (`drift`), the measured
    signals carry its wave-frequency motion (`wave_frequency_motion`); `g` is the RAO table's."""

    g: float
    drift: bool = True
    wave_frequency_motion: bool = True


@dataclass(frozen=True)
class StepParams:
    """The constants of a control step, from the env's config (baked into a compiled graph)."""

    U0: float  # m/s, nominal speed
    integrator: str  # "rk4" or "euler"
    sub_step: float  # s
    substeps: int  # sub-steps per control interval
    control_interval: float  # s
    switch_radius: float  # m
    n_waypoints: int
    reward_kind: str  # "boundary" or "gaussian": the tracking term of the reward
    b: float  # m
    a: float
    sigma: float  # m
    c_delta_dot: float  # per (deg/s)^2
    sse_enabled: bool
    k_i: float  # 1/s
    sse_limit: float  # m
    sse_band: float  # m
    sse_rate_band: float  # m/s
    sse_reset_on_switch: bool
    corridor: float  # m
    episode_length: float  # s
    observe_rudder: bool = False  # append the actual rudder angle (command sign) to the observation
    observe_previous_action: bool = False  # ... and then the previous rudder command
    observe_yaw_rate: bool = False  # ... and then the yaw rate r
    observe_path_preview: bool = False  # ... and then the distance to the piece's end, the next curvature
    rudder_rate_on: str = "actual"  # the penalty's delta_dot: "actual" rudder or "command" change
    vessel: str = "mariner"  # a key of vessel_env.ships.vessels.VESSELS
    shaft_rpm: float = 0.0  # rpm held by the container ship and the tanker
    depth: float = 100.0  # m, the tanker's water depth
    U_nominal: float = 0.0  # m/s, the container's or tanker's nominal speed (the observation's u is about it)
    curved: bool = False  # the path is a chain of pieces (lines and arcs), not straight segments
    n_pieces: int = 0
    # the drifting current (current=gauss_markov): its speed's and direction's Gauss-Markov constants
    # (vessel_env.task.currents), sampled every control interval; None: the current is stationary
    drift: DriftParams | None = None
    gust: DriftParams | None = None  # a gusty wind's Gauss-Markov constants (sampled every control interval)
    waves: WaveParams | None = None  # a sea (waves=jonswap); None: calm water

    @property
    def carries_command(self) -> bool:
        """Whether a step reads the previous rudder command (observed, or penalised on its change)."""
        return self.observe_previous_action or self.rudder_rate_on == "command"


class StepResult(NamedTuple):
    ship: ShipState
    wp_index: Tensor
    errors: PathErrors
    psi_tilde: Tensor
    observation: Tensor
    y_ss: Tensor
    t: Tensor
    reward_terms: tuple[Tensor, Tensor, Tensor]  # in the order of REWARD_TERMS
    reward: Tensor  # (B,), the tracking term plus the rudder-rate penalty
    # (B,) flags as 1.0 / 0.0 in the state's dtype, not bool: a compiled kernel that stores bools is
    # not vectorised by Inductor on CPU (the whole fused step ran ~4x slower at 16k ships)
    terminated: Tensor
    truncated: Tensor
    non_finite: Tensor  # a state variable or observation entry was NaN or inf (then terminated)
    # a drifting current's samples after the step: (V_c, beta_c, V_c_next, beta_c_next); None if stationary
    current: tuple[Tensor, Tensor, Tensor, Tensor] | None = None
    # a gusty wind's samples after the step: (V_w, beta_w, V_w_next, beta_w_next); None if steady or calm
    wind: tuple[Tensor, Tensor, Tensor, Tensor] | None = None
    # in a sea: the components' phases after the step (B, N), and what the ship measures of its path,
    # (y_e, psi_tilde, gamma_p, r) with the wave-frequency motion (the observation's source); None in calm water
    wave_phase: Tensor | None = None
    measured: tuple[Tensor, Tensor, Tensor, Tensor] | None = None


def surge_over_ground(ship, U0: float, vessel: str = "mariner") -> Tensor:
    """The absolute surge speed (m/s): mariner.m's u is a perturbation about U0, the others' absolute."""
    return U0 + ship.u if vessel == "mariner" else ship.u


def heading_error_and_rate(ship, errors: PathErrors, U0: float, vessel: str = "mariner") -> tuple[Tensor, Tensor]:
    """psi_tilde = ssa(psi - gamma_p) and the cross-track rate y_e_dot (the velocity over ground
    normal to the path: d/dt of eq. 2 on a line, and of the distance to the circle on an arc)."""
    psi_tilde = wrap_to_pi(ship.psi - errors.gamma_p)
    return psi_tilde, surge_over_ground(ship, U0, vessel) * torch.sin(psi_tilde) + ship.v * torch.cos(psi_tilde)


def path_preview(errors: PathErrors, pieces: Tensor | None, index: Tensor) -> tuple[Tensor, Tensor]:
    """The path ahead: the distance (m) along it to the end of the active segment or piece (0 once
    past it), and the next piece's curvature (1/m; 0 after the last piece and on straight-line paths,
    `pieces` None, whose corners are not arcs)."""
    remaining = (errors.length - errors.x_e).clamp_min(0.0)
    if pieces is None:
        return remaining, torch.zeros_like(remaining)
    return remaining, piece_at(pieces, index + 1)[..., PIECE_FIELDS.index("kappa")]


def observe(
    ship,
    errors: PathErrors,
    y_ss: Tensor,
    U0: float,
    observe_rudder: bool = False,
    vessel: str = "mariner",
    U_nominal: float = 0.0,
    previous_action: Tensor | None = None,
    observe_yaw_rate: bool = False,
    preview: tuple[Tensor, Tensor] | None = None,
) -> tuple[Tensor, Tensor, Tensor]:
    """psi_tilde, the observation x = [y_e + y_ss, y_e_dot, psi_tilde, psi_tilde_dot, u, v] (eqs. 10,
    18), and a (B,) bool: every state variable and observation entry is finite. With `observe_rudder`
    the observation has a 7th entry, the actual rudder angle in the command's sign (the vessel's
    `rudder_sign` times its delta: mariner.m's delta is the hydrodynamic angle, opposite to the command);
    a given `previous_action` (the last rudder command, rad) comes after it, with `observe_yaw_rate`
    the yaw rate r (rad/s): on an arc psi_tilde_dot is r less the path's turn rate, so with r the
    turn rate is observed too; a given `preview` (`path_preview`) comes last.

    u is the surge deviation from the nominal speed for every vessel (mariner.m's own u; the container's
    and tanker's absolute u minus `U_nominal`). psi_tilde_dot is r on a straight line and
    r - kappa * (speed along the path) on an arc of curvature kappa.

    Non-finite entries of the observation read as 0, so that no NaN reaches a network or the replay
    buffer (even a terminal transition's next observation is multiplied by 0 in the TD target, and
    NaN * 0 is NaN); the flag says where that happened, and the step terminates those episodes.
    """
    psi_tilde, y_e_dot = heading_error_and_rate(ship, errors, U0, vessel)
    psi_tilde_dot = ship.r
    if isinstance(errors.curvature, Tensor):
        along = surge_over_ground(ship, U0, vessel) * torch.cos(psi_tilde) - ship.v * torch.sin(psi_tilde)
        psi_tilde_dot = ship.r - errors.curvature * along
    u = ship.u if vessel == "mariner" else ship.u - U_nominal
    # stacked as (6, B) and viewed as (B, 6): compiled, a kernel storing an interleaved (B, 6) tensor
    # is a scalar loop on CPU (~10x slower at 16k ships); the values are the same either way
    entries = [errors.y_e + y_ss, y_e_dot, psi_tilde, psi_tilde_dot, u, ship.v]
    entries += [VESSELS[vessel].rudder_sign * ship.delta] if observe_rudder else []
    entries += [previous_action] if previous_action is not None else []
    entries += [ship.r] if observe_yaw_rate else []
    entries += list(preview) if preview is not None else []
    observation = torch.stack(entries, dim=0).movedim(0, -1)
    # one comparison on a sum of magnitudes: NaN or inf anywhere makes it non-finite (y_ss and the
    # observation derive from these); a where on |x| < inf is nan_to_num that compiles to a vector loop
    finite = sum(s.abs() for s in ship) + errors.y_e.abs() + y_e_dot.abs() + psi_tilde.abs() < math.inf
    return psi_tilde, torch.where(observation.abs() < math.inf, observation, 0.0), finite


def wave_encounter(p: StepParams, ship, sea: Sea) -> tuple[Tensor, Tensor]:
    """The waves' direction relative to each ship, beta = beta_wave - psi (B,), and the components'
    encounter frequencies (B, N) at the ship's speed over ground."""
    beta = sea.beta_wave - ship.psi
    U = torch.sqrt(surge_over_ground(ship, p.U0, p.vessel) ** 2 + ship.v**2)
    return beta, encounter_frequency(sea.omega, U, beta, p.waves.g)


def wave_loads(p: StepParams, sea: Sea, beta: Tensor) -> tuple[Tensor, ...]:
    """The sea's drift loads on the ship in BODY axes in the model's `tau_ext` layout: (X, Y, N) in N and
    N m, with the container ship's roll moment K = 0 (the tables hold the horizontal plane only)."""
    # distinct tensors, not views of one: a compiled while_loop refuses inputs that alias each other
    X, Y, N = (load.clone() for load in drift_loads(sea.tables.drift_at(beta), sea.amplitude, sea.phase))
    return (X, Y, torch.zeros_like(X), N) if p.vessel == "container" else (X, Y, N)


def measured_ship(p: StepParams, ship, sea: Sea):
    """The ship as its sensors see it: its low-frequency state plus the sea's wave-frequency motion
    (Fossen 2021, §10.2.3): surge and sway displacements rotated into NED by psi, the yaw angle, and the
    velocities u, v, r."""
    beta, omega_e = wave_encounter(p, ship, sea)
    eta, nu = wave_frequency_motion_parts(*sea.tables.motion_parts_at(beta), sea.amplitude, sea.phase, omega_e)
    c, s = torch.cos(ship.psi), torch.sin(ship.psi)
    return ship._replace(
        x=ship.x + c * eta[0] - s * eta[1],
        y=ship.y + s * eta[0] + c * eta[1],
        psi=ship.psi + eta[2],
        u=ship.u + nu[0],
        v=ship.v + nu[1],
        r=ship.r + nu[2],
    )


def sensed(p: StepParams, ship, errors: PathErrors, sea: Sea | None, path: Tensor, index: Tensor):
    """What the ship measures of itself and of its path (the ship, its path errors on the active segment
    or piece): in a sea with `p.waves.wave_frequency_motion`, the measured ship (`measured_ship`) and its
    errors; otherwise the ship and `errors` as they are."""
    if p.waves is None or not p.waves.wave_frequency_motion:
        return ship, errors
    seen = measured_ship(p, ship, sea)
    return seen, (piece_errors if p.curved else path_errors)(seen.x, seen.y, path, index)


def integrate(
    p: StepParams,
    ship: ShipState,
    ui: Tensor,
    current_north: Tensor,
    current_east: Tensor,
    drift: tuple[Tensor, Tensor, Tensor, Tensor] | None = None,
    wind: tuple[Tensor, ...] | None = None,
    tau: tuple[Tensor, ...] | None = None,
) -> ShipState:
    """`p.substeps` integrator sub-steps of the ship in current, command ui held (rad, positive turns
    to starboard; the model gets `command_sign * ui`).

    A drifting current comes as `drift` = (V_c, beta_c, V_c_dot, beta_c_dot): its speed and direction
    at the step's start and their rates, constant over the step (MSS's linear interpolation between
    samples). They are integrated with the ship, so every integrator stage sees the current of its
    own time; `current_north` and `current_east` are then unused. A wind comes as `wind` = (V_w,
    beta_w), its speed (m/s) and the direction it blows towards (rad), and a gusty one as (V_w, beta_w,
    V_w_dot, beta_w_dot), integrated with the ship as the drifting current is. Its loads
    (`dynamics.wind_loads_on`) are those on the ship at each sub-step's start, held over the sub-step
    as the command is (MSS's simulations compute tau_wind once per sample time). Evaluated at every
    RK4 stage they left the compiled Mariner at ~0.4 of its calm-air steps/s at 16k ships, held per
    sub-step at ~0.8 (benchmarks/disturbances.py), for a heading that changes by hundredths of a
    degree within a 0.1 s sub-step. `tau`, loads in the model's `tau_ext` layout (a sea's drift, which
    varies at the wave groups' difference frequencies), is held over the whole step and added to the wind's.
    """
    step = INTEGRATORS[p.integrator]
    state_type = STATE_TYPES[p.vessel]
    if p.vessel == "mariner":
        derivatives = partial(ship_derivatives, ui=ui, U0=p.U0)
    elif p.vessel == "container":
        derivatives = partial(container_derivatives, delta_c=ui, shaft_rpm=p.shaft_rpm)
    else:
        derivatives = partial(tanker_derivatives, delta_c=-ui, shaft_rpm=p.shaft_rpm, depth=p.depth)
    n_ship = len(ship)
    gusty = wind is not None and len(wind) == 4
    n_wind = n_ship + (2 if drift is not None else 0)  # where a gusty wind's speed and direction ride

    extra = () if wind is None else tuple(wind[2:])  # a gusty wind's rates

    def f(x: tuple, loads: dict) -> tuple:
        ship_x = state_type(*x[:n_ship])
        if drift is None:
            rates = derivatives(ship_x, current_north=current_north, current_east=current_east, **loads)
            return (*rates, *extra)
        V_c_dot, beta_c_dot = drift[2], drift[3]
        now = ned_current(x[n_ship], x[n_ship + 1], V_c_dot, beta_c_dot)
        rates = derivatives(
            ship_x,
            current_north=now.north,
            current_east=now.east,
            current_rate=(now.north_dot, now.east_dot),
            **loads,
        )
        return (*rates, V_c_dot, beta_c_dot, *extra)

    def substep(s: tuple) -> tuple:
        loads = {} if tau is None else {"tau_ext": tau}
        if wind is not None:
            V_w, beta_w = (s[n_wind], s[n_wind + 1]) if gusty else wind
            blown = wind_loads_on(p.vessel, state_type(*s[:n_ship]), p.U0, V_w, beta_w)
            # the same layout, summed by index (zip(strict=True) breaks a compiled while_loop's body)
            loads = {"tau_ext": blown if tau is None else tuple(blown[k] + tau[k] for k in range(len(tau)))}
        return tuple(step(partial(f, loads=loads), s, p.sub_step))

    start = (*ship, *(drift[:2] if drift is not None else ()), *(wind[:2] if gusty else ()))
    if not torch.compiler.is_compiling():
        state = start
        for _ in range(p.substeps):
            state = substep(state)
        return state_type(*state[:n_ship])
    count = torch.zeros((), dtype=torch.int64, device=ship.x.device)
    # while_loop refuses carries that alias each other (a reset stores one zero tensor as u, v, r, delta)
    carry = (count, *(x.clone() for x in start))
    out = while_loop(lambda i, *_: i < p.substeps, lambda i, *s: (i + 1, *substep(s)), carry)
    return state_type(*out[1 : 1 + n_ship])


def _move_on(
    params: DriftParams, h: float, V_next: Tensor, beta_next: Tensor, V_mean: Tensor, beta_mean: Tensor, noise: Tensor
) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    """A drifting speed and direction one sample on: the samples that were next, and the new next ones."""
    speed, direction = params.components(V_mean, beta_mean)
    after_V = gauss_markov_step(V_next, speed, h, noise[..., 0])
    return V_next, beta_next, after_V, gauss_markov_step(beta_next, direction, h, noise[..., 1])


def control_step(
    p: StepParams,
    ship0: ShipState,
    ui: Tensor,
    V_c: Tensor,
    beta_c: Tensor,
    path: Tensor,
    wp_index: Tensor,
    t: Tensor,
    y_ss: Tensor,
    ui_prev: Tensor | None = None,
    drift: CurrentDrift | None = None,
    wind: tuple[Tensor, Tensor] | WindGust | None = None,
    sea: Sea | None = None,
) -> StepResult:
    """Advance every ship by one control interval under the commanded rudder ui (rad, (B,)).

    `path` is the path's geometry: the waypoints (B, N, 2) on straight-line paths, the lines and arcs
    (B, P, 5) on curved ones (`vessel_env.task.path`); `wp_index` is the active segment or piece.
    `ui_prev` is the previous command (rad), needed when `p.carries_command`. A drifting current
    (`p.drift`) needs `drift`: V_c, beta_c are its samples at the step's start, `drift` the next ones,
    which the current reaches at the step's end (the sample time is the control interval). Where a
    wind blows, `wind` = (V_w, beta_w), or for a gusty one (`p.gust`) a `WindGust`, moved on as the
    drifting current is. In a sea (`p.waves`), `sea` is its state at the step's start: its drift loads
    on the ship at the step's start are held over the step, its phases move on at the encounter
    frequencies, and the observation (with the SSE integral it feeds) is made of the measured ship,
    its low-frequency motion plus the wave-frequency motion; the reward, the corridor and the switching
    see the low-frequency motion.
    """
    current = wind_after = phase = None
    h = p.control_interval
    tau = None
    if p.waves is not None:
        beta, omega_e = wave_encounter(p, ship0, sea)
        tau = wave_loads(p, sea, beta) if p.waves.drift else None
        phase = torch.remainder(sea.phase + omega_e * h, 2 * math.pi)
    if p.gust is not None:
        wind_after = _move_on(p.gust, h, wind.V_w_next, wind.beta_w_next, wind.V_w_mean, wind.beta_w_mean, wind.noise)
        wind = (wind.V_w, wind.beta_w, (wind.V_w_next - wind.V_w) / h, (wind.beta_w_next - wind.beta_w) / h)
    if p.drift is None:
        ship = integrate(p, ship0, ui, *current_ned(V_c, beta_c), wind=wind, tau=tau)
    else:
        rates = ((drift.V_c_next - V_c) / h, (drift.beta_c_next - beta_c) / h)
        ship = integrate(p, ship0, ui, V_c, beta_c, (V_c, beta_c, *rates), wind, tau)
        current = _move_on(p.drift, h, *drift)
    wp_prev = wp_index
    if p.curved:
        wp_index = next_piece_index(piece_errors(ship.x, ship.y, path, wp_index), wp_index, p.n_pieces)
        errors = piece_errors(ship.x, ship.y, path, wp_index)
    else:
        errors = path_errors(ship.x, ship.y, path, wp_index)
        wp_index = next_wp_index(errors, wp_index, p.switch_radius, p.n_waypoints)
        errors = path_errors(ship.x, ship.y, path, wp_index)
    seen, seen_errors = sensed(p, ship, errors, None if sea is None else sea._replace(phase=phase), path, wp_index)
    if p.sse_enabled:
        switched = wp_index != wp_prev if p.sse_reset_on_switch else None
        y_e_dot = heading_error_and_rate(seen, seen_errors, p.U0, p.vessel)[1]
        band, rate_band = p.sse_band, p.sse_rate_band
        y_ss = integrate_steady_state_error(
            y_ss, seen_errors.y_e, p.control_interval, p.k_i, p.sse_limit, band, switched, y_e_dot, rate_band
        )
    t = t + p.control_interval
    previous = ui if p.observe_previous_action else None  # the next step's previous command is this one
    preview = path_preview(seen_errors, path if p.curved else None, wp_index) if p.observe_path_preview else None
    psi_tilde, observation, finite = observe(
        seen, seen_errors, y_ss, p.U0, p.observe_rudder, p.vessel, p.U_nominal, previous, p.observe_yaw_rate, preview
    )
    measured = None
    if p.waves is not None:
        measured = (seen_errors.y_e, psi_tilde, seen_errors.gamma_p, seen.r)
        psi_tilde = wrap_to_pi(ship.psi - errors.gamma_p)  # the reward's, of the low-frequency motion

    if p.rudder_rate_on == "command":
        delta_dot_deg = torch.rad2deg(ui - ui_prev) / p.control_interval
    else:
        delta_dot_deg = torch.rad2deg(ship.delta - ship0.delta) / p.control_interval
    terms = (
        boundary_reward(errors.y_e, psi_tilde, p.b),
        gaussian_reward(errors.y_e, psi_tilde, p.a, p.sigma),
        rudder_rate_penalty(delta_dot_deg, p.c_delta_dot),
    )
    # a non-finite step pays nothing (the Gaussian of a NaN y_e is NaN): no NaN reaches the buffer
    terms = tuple(torch.where(finite, term, 0.0) for term in terms)
    tracking = terms[0] if p.reward_kind == "boundary" else terms[1]

    terminated = ~finite | (errors.y_e.abs() > p.corridor)
    truncated = t >= p.episode_length - 1e-6 * p.control_interval
    dtype = observation.dtype
    return StepResult(
        ship,
        wp_index,
        errors,
        psi_tilde,
        observation,
        y_ss,
        t,
        terms,
        tracking + terms[2],
        terminated.to(dtype),
        truncated.to(dtype),
        (~finite).to(dtype),
        current,
        wind_after,
        phase,
        measured,
    )
