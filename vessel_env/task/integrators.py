"""Fixed-step integrators with a zero-order hold on the input (MSS `rk4.m`, `euler2.m`).

A state is a tuple of tensors (one per state variable, or a single `(..., n)` tensor in a
1-tuple) and `f(state) -> derivatives` returns a tuple of the same structure. The input is held
constant over the step by closing over it in `f` (for example with `functools.partial`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from torch import Tensor

State = tuple[Tensor, ...]
Derivative = Callable[[State], Sequence[Tensor]]


def _axpy(x: State, h: float, k: Sequence[Tensor]) -> State:
    return tuple(xi + h * ki for xi, ki in zip(x, k, strict=True))


def euler_step(f: Derivative, x: State, h: float) -> State:
    """Forward Euler, x_{k+1} = x_k + h f(x_k) (MSS `euler2.m`)."""
    return _axpy(x, h, f(x))


def rk4_step(f: Derivative, x: State, h: float) -> State:
    """Classic four-stage Runge-Kutta (MSS `rk4.m`), local error O(h^5)."""
    k1 = f(x)
    k2 = f(_axpy(x, 0.5 * h, k1))
    k3 = f(_axpy(x, 0.5 * h, k2))
    k4 = f(_axpy(x, h, k3))
    return tuple(xi + (h / 6.0) * (a + 2.0 * b + 2.0 * c + d) for xi, a, b, c, d in zip(x, k1, k2, k3, k4, strict=True))


INTEGRATORS: dict[str, Callable[[Derivative, State, float], State]] = {"rk4": rk4_step, "euler": euler_step}
