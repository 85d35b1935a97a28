"""Fused collection: the actor with Ornstein-Uhlenbeck noise, then the env's control step, on plain tensors.

`FusedCollector.collect()` returns what TorchRL's `Collector(env, actor + OU,
reset_at_each_iter=True)` returns for one episode of every ship, restricted to the keys the
trainer uses, (ships, steps):

    observation, action, is_init, ("next", observation | reward | done | terminated | truncated)

and with the same numbers: the same reset (`env.reset()`, partial resets of terminated ships through
`env.reset(td)` with "_reset"), the same OU process (TorchRL's `OrnsteinUhlenbeckProcessModule`:
its theta, mu, sigma, dt and annealed eps, its noise and step counters cleared where `is_init` is
set, Gaussian draws from torch's global generator in the same order) and the same bounds (tanh onto
the action spec, then the spec's clamp). Eagerly it equals the Collector's output (tested); compiled
it agrees to float tolerance.

Why not TorchRL's Collector: at 16 ships one step of the Collector with the policy compiled
(`compile_policy=True`) and the env step compiled costs ~1.5 ms, of which the two graphs are
~0.4 ms; the rest is per-step TensorDict work (env output assembly, InitTracker, the carrier's
copies and device casts). Here two compiled calls per step (the exploration policy; the env's
control step, the same compiled graph the evaluation env runs) read and return plain tensors, and
the (ships, steps) TensorDict is assembled once per iteration (docs/performance.md). Actor, noise
and env in one graph ran ~1.4x faster, but made a second `while_loop` graph to compile (~10 s,
more than it saves in a default run).
"""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import torch
from tensordict import TensorDict
from torch import Tensor, nn
from torchrl.envs import EnvBase
from torchrl.modules import OrnsteinUhlenbeckProcessModule

from vessel_env.compiling import compile_or_eager
from vessel_env.task.control_step import CurrentDrift, Sea, WindGust
from vessel_env.task.env import DRIFT_KEYS, ShipPathEnv
from vessel_env.training.overrides import OUConstants, ou_noise, tanh_module_map, tanh_normal_map

# the env state a control step reads, in `_explore_and_step`'s argument order
COLLECTED_KEYS = (
    "observation",
    "action",
    "is_init",
    ("next", "observation"),
    ("next", "reward"),
    ("next", "done"),
    ("next", "terminated"),
    ("next", "truncated"),
)


class CarriedState(NamedTuple):
    """What a control step reads of every ship and the next step carries on (`control_step`'s inputs
    after the rudder command, in its order)."""

    ship: tuple  # the vessel's state type (`dynamics.STATE_TYPES`)
    V_c: Tensor
    beta_c: Tensor
    path: Tensor  # the waypoints (B, N, 2), or on curved paths the pieces (B, P, 5)
    wp_index: Tensor
    t: Tensor
    y_ss: Tensor
    ui_prev: Tensor | None = None  # the last rudder command, where the step reads it (`carries_command`)
    # a drifting current's next samples and mean (`env.DRIFT_KEYS`), where the current drifts
    drift: tuple[Tensor, Tensor, Tensor, Tensor] | None = None
    # (V_w, beta_w) where a wind blows (`env.WIND_KEYS`), then a gusty one's `env.GUST_KEYS`
    wind: tuple[Tensor, ...] | None = None
    # in a sea: the components' amplitudes, the waves' direction and the phases (`control_step.Sea`'s first three)
    waves: tuple[Tensor, Tensor, Tensor] | None = None

    def flat(self) -> tuple[Tensor, ...]:
        """Its tensors in the order of the env's `step_state_keys`."""
        rest = (*(self.drift or ()), *(self.wind or ()), *(self.waves or ()))
        return (*self.ship, *(x for x in self[1:8] if x is not None), *rest)

    def step_args(self, noise: Tensor | None, gust_noise: Tensor | None = None, sea: tuple | None = None) -> tuple:
        """`control_step`'s arguments after the ship and the command, given the drift's and gusts' draws
        and, in a sea, its constants (the components' frequencies and the tables)."""
        drift = None if self.drift is None else CurrentDrift(*self.drift, noise)
        wind = WindGust(*self.wind, gust_noise) if gust_noise is not None else self.wind
        waves = None if self.waves is None else Sea(*self.waves, *sea)
        return (*self[1:7], self.ui_prev, drift, wind, waves)


def _explore(
    backbone: nn.Module,
    low: float,
    high: float,
    ou: OUConstants,
    observation: Tensor,
    is_init: Tensor,
    prev_noise: Tensor,
    noise_steps: Tensor,
    eps: Tensor,
    gaussian: Tensor,
) -> tuple[Tensor, Tensor, Tensor]:
    """Actor + OU noise with TorchRL's formulas; returns the action, the noise and the step counters."""
    action = tanh_module_map(backbone(observation), low, high)
    # the OU module's noise and step counters, cleared at an episode start
    prev_noise = torch.where(is_init, 0.0, prev_noise)
    noise_steps = torch.where(is_init.squeeze(-1), 0, noise_steps)
    noise = ou_noise(prev_noise, noise_steps, gaussian, ou)
    action = (action + eps * noise).clamp(low, high)  # the safe module's projection onto the spec
    return action, noise, noise_steps + 1


def _sample(
    net: nn.Module,
    low: float,
    high: float,
    observation: Tensor,
    is_init: Tensor,
    prev_noise: Tensor,
    noise_steps: Tensor,
    eps: Tensor,
    gaussian: Tensor,
) -> tuple[Tensor, Tensor, Tensor]:
    """A stochastic actor's sample with TorchRL's TanhNormal formulas (`_explore`'s signature; the OU
    arguments are unused): loc + scale * gaussian, then its safe tanh, then the affine map onto the bounds."""
    loc, scale = net(observation)
    return tanh_normal_map(loc + scale * gaussian, low, high), gaussian, noise_steps + 1


class FusedCollector:
    """One episode of every ship per `collect()` call, exploring with `actor` + `ou`, or by sampling a
    stochastic actor (`ou` None).

    Args:
        env: the training env (a `ShipPathEnv`, or a TransformedEnv around one).
        backbone: the actor's plain module from observation to the pre-tanh output
            (`builders.actor_backbone`), the TanhModule's map onto `action_spec` applied here; with `ou`
            None the stochastic actor's network, observation -> (loc, scale) (`builders.policy_net`),
            sampled as TorchRL's TanhNormal onto `action_spec` with a standard normal per step and ship.
        action_spec: the env's bounded action spec.
        ou: TorchRL's OU module; its state (eps) is read at every call, so `ou.step()` anneals here.
        compile: compile the exploration policy (the env step follows the env's own `env.compile`).
    """

    def __init__(
        self,
        env: EnvBase,
        backbone: nn.Module,
        action_spec,
        ou: OrnsteinUhlenbeckProcessModule | None,
        *,
        compile: bool,
    ) -> None:
        base = env.base_env if hasattr(env, "base_env") else env
        if not isinstance(base, ShipPathEnv):
            raise TypeError(f"FusedCollector needs a ShipPathEnv, got {type(base).__name__}")
        self.env = base
        self.steps = base.env_cfg.steps_per_episode
        self.ou = ou
        low, high = (float(b.reshape(-1)[0]) for b in (action_spec.space.low, action_spec.space.high))
        if ou is None:
            explore, self._eps = partial(_sample, backbone, low, high), torch.zeros((), device=base.device)
        else:
            explore = partial(_explore, backbone, low, high, OUConstants.of(ou))
        # two compiled calls per step: the exploration policy, and the env's own control step (compiled
        # with `env.compile` by `compiled_control_step`, shared with the evaluation env)
        self._explore = compile_or_eager(explore, "the exploration policy", dynamic=False) if compile else explore
        self._control_step = base._control_step
        self._state_keys = base.step_state_keys  # the keys of CarriedState.flat(), in order
        self._state_type, self._n_ship_fields = base.state_type, len(base.ship_keys)

    def _carried(self, values) -> CarriedState:
        """A CarriedState from tensors in the order of `step_state_keys`."""
        n, values = self._n_ship_fields, list(values)
        waves = None
        if self.env.wavy:
            waves, values = tuple(values[-3:]), values[:-3]
        n_wind = len(self.env.wind_keys)
        wind = tuple(values[-n_wind:]) if n_wind else None
        if n_wind:
            values = values[:-n_wind]
        drift = tuple(values[-len(DRIFT_KEYS) :]) if self.env.drifts else None
        rest = values[n : len(values) - (len(DRIFT_KEYS) if self.env.drifts else 0)]
        return CarriedState(self._state_type(*values[:n]), *rest, drift=drift, wind=wind, waves=waves)

    @property
    def frames_per_batch(self) -> int:
        return self.env.batch_size.numel() * self.steps

    def _start(self) -> tuple[Tensor, CarriedState, Tensor, Tensor, Tensor]:
        """A fresh episode of every ship: observation, state, is_init, OU noise and its step counters."""
        env, B = self.env, self.env.batch_size
        td = env.reset()
        observation = td.get("observation")
        is_init = torch.ones((*B, 1), dtype=torch.bool, device=env.device)
        noise = torch.zeros((*B, 1), dtype=observation.dtype, device=env.device)
        noise_steps = torch.zeros(B, dtype=torch.int64, device=env.device)
        return observation, self._carried([td.get(k) for k in self._state_keys]), is_init, noise, noise_steps

    @torch.no_grad()
    def warm_up(self) -> None:
        """One step from a reset (compiles the step), leaving every random generator as it was."""
        env_rng, torch_rng = self.env.rng.get_state(), torch.get_rng_state()
        observation, state, is_init, noise, noise_steps = self._start()
        self._step(observation, is_init, noise, noise_steps, torch.randn_like(noise), state)
        self.env.rng.set_state(env_rng)
        torch.set_rng_state(torch_rng)

    @torch.no_grad()
    def collect(self) -> TensorDict:
        env, B = self.env, self.env.batch_size
        observation, state, is_init, noise, noise_steps = self._start()
        out = {key: [] for key in COLLECTED_KEYS}
        for _ in range(self.steps):
            # as the OU module's randn_like (or TanhNormal's rsample), same generator and order
            gaussian = torch.randn_like(noise)
            action, noise, noise_steps, step = self._step(observation, is_init, noise, noise_steps, gaussian, state)
            terminated, truncated = step.terminated.bool().unsqueeze(-1), step.truncated.bool().unsqueeze(-1)
            done = terminated | truncated
            for key, value in zip(
                COLLECTED_KEYS,
                (
                    observation,
                    action,
                    is_init,
                    step.observation,
                    step.reward.unsqueeze(-1),
                    done,
                    terminated,
                    truncated,
                ),
                strict=True,
            ):
                out[key].append(value)
            observation = step.observation
            ui_prev = None if state.ui_prev is None else action.squeeze(-1)
            state = state._replace(ship=step.ship, wp_index=step.wp_index, t=step.t, y_ss=step.y_ss, ui_prev=ui_prev)
            if step.current is not None:  # the drifting current's samples move on (its mean stays)
                V_c, beta_c, V_c_next, beta_c_next = step.current
                state = state._replace(V_c=V_c, beta_c=beta_c, drift=(V_c_next, beta_c_next, *state.drift[2:]))
            if step.wind is not None:  # and so do the gusts'
                state = state._replace(wind=(*step.wind, *state.wind[4:]))
            if step.wave_phase is not None:  # and the sea's phases
                state = state._replace(waves=(*state.waves[:2], step.wave_phase))
            is_init = torch.zeros_like(is_init)
            if done.any():  # a terminated ship starts afresh (a device sync on CUDA, only here)
                observation, state, is_init = self._partial_reset(observation, state, done)
        batch = {key: torch.stack(values, dim=1) for key, values in out.items()}
        return TensorDict(batch, batch_size=(*B, self.steps), device=env.device)

    def _step(self, observation, is_init, noise, noise_steps, gaussian, state: CarriedState):
        eps = self._eps if self.ou is None else self.ou.eps
        action, noise, noise_steps = self._explore(observation, is_init, noise, noise_steps, eps, gaussian)
        # the env's own draw for the drifting current, after the exploration's (the order of env.step)
        draws = self.env.current_noise(), self.env.gust_noise()
        sea = (self.env.sea_omega, self.env.sea_tables) if self.env.wavy else None
        step = self._control_step(state.ship, action.squeeze(-1), *state.step_args(*draws, sea))
        return action, noise, noise_steps, step

    def _partial_reset(self, observation: Tensor, state: CarriedState, done: Tensor):
        """New starts for the done rows (the env's partial reset); the other rows keep their state."""
        values = state.flat()
        td = TensorDict(dict(zip(self._state_keys, values, strict=True)), batch_size=self.env.batch_size)
        reset = self.env.reset(td.set("observation", observation).set("_reset", done), set_state=False)
        rows = done.squeeze(-1)

        def merged(key, old: Tensor) -> Tensor:
            return torch.where(rows.view(-1, *([1] * (old.ndim - 1))), reset.get(key), old)

        state = self._carried([merged(key, old) for key, old in zip(self._state_keys, values, strict=True)])
        return merged("observation", observation), state, done.clone()
