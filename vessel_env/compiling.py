"""torch.compile with an eager fallback: a platform or graph that cannot compile warns once and runs.

The project compiles three things (`env.compile`: the env's control step and the collection step;
`train.compile_update`: the DDPG loss). Each is compiled with `fullgraph=True`, so a graph break is
an error rather than a silent split into many small graphs, and the first call that fails to
compile (no C++ compiler, an unsupported platform, a graph break) warns once, naming what was
being compiled and the cause, and the function runs eagerly from then on: slower (docs/performance.md gives
the factors), never wrong and never silently slow.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any

import torch
from torch._dynamo.exc import FailOnRecompileLimitHit, TorchDynamoException

try:  # Inductor's own error type (newer torch); BackendCompilerFailed wraps it otherwise
    from torch._inductor.exc import InductorError
except ImportError:  # pragma: no cover - older torch
    InductorError = TorchDynamoException

# FailOnRecompileLimitHit: a process that builds envs of more vessels, path kinds or ship counts than
# torch._dynamo.config.recompile_limit (8) compiles one more graph of the same code than dynamo keeps
COMPILE_ERRORS = (TorchDynamoException, InductorError, FailOnRecompileLimitHit)
# Inductor options of the env's control-step graph. Its CPU tiling heuristic turns vectorisation
# off for a kernel with many strided loads (the (B, N, 2) waypoints), which made the fused path and
# reward kernel a scalar loop, ~4x slower at 16k ships (docs/performance.md). And Inductor keeps no
# graph with a higher-order op in its on-disk FX graph cache unless the op is named here: the
# control step's sub-steps are a `while_loop`, ~7 s more compiling in every process without the
# cache. Bypassing is Inductor's default because some higher-order ops (user Triton kernels) carry
# state outside the graph; a `while_loop`'s condition and body are traced graphs, and the cache key
# holds their code and constants (tests/test_collection.py: a changed body constant misses, a
# repeated one hits with the same result).
INDUCTOR_OPTIONS = {
    "cpp.enable_tiling_heuristics": False,
    "unsafe_marked_cacheable_functions": ["torch.ops.higher_order.while_loop"],
}


# AOTAutograd keeps no graph with a custom autograd.Function in its on-disk cache unless allowed: the
# compiled update's CompiledReLU (vessel_env.training.overrides) and SAC / CrossQ's TanhNormal
# (TorchRL's _SafeTanh) are such Functions, so every process traced and partitioned their joint
# graphs again (~1 s for DDPG's update, ~5 s for SAC's, with Inductor's cache warm). Dynamo traces a
# Function's forward and backward into the graph, so the cache key holds their code. Process-wide: it
# only lets such graphs be cached.
torch._functorch.config.autograd_cache_allow_custom_autograd_functions = True


def graph_budget(graphs: int):
    """A context in which dynamo keeps `graphs` compiled graphs of one function (at least its default
    limit, 8), for a study that builds that many envs or models in one process: past the limit every
    further graph would run eagerly (FailOnRecompileLimitHit, the warned fallback), ~10x slower."""
    limit = max(torch._dynamo.config.recompile_limit, graphs)
    return torch._dynamo.config.patch(recompile_limit=limit, accumulated_recompile_limit=max(256, 4 * limit))


class CompileFallbackWarning(RuntimeWarning):
    """torch.compile failed for a function that now runs eagerly."""


class CompiledOrEager:
    """`fn` through torch.compile, or `fn` itself once compiling it has failed."""

    def __init__(self, fn: Callable, what: str, **compile_kwargs: Any) -> None:
        self.eager = fn
        self.what = what
        self.compiled: Callable | None = torch.compile(fn, fullgraph=True, **compile_kwargs)

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        if self.compiled is None:
            return self.eager(*args, **kwargs)
        try:
            return self.compiled(*args, **kwargs)
        except COMPILE_ERRORS as err:
            # BackendCompilerFailed carries the backend's own exception: name that one
            inner = getattr(err, "inner_exception", None) or err
            lines = str(inner).strip().splitlines()
            if isinstance(err, FailOnRecompileLimitHit):
                limit = torch._dynamo.config.recompile_limit
                lines = [f"one graph more than torch._dynamo.config.recompile_limit={limit} allows in this process"]
            warnings.warn(
                f"torch.compile failed for {self.what} ({type(inner).__name__}: {lines[0] if lines else ''}); "
                "running it eagerly "
                "(slower, same results). Set the compile option off to skip the attempt.",
                CompileFallbackWarning,
                stacklevel=2,
            )
            self.compiled = None
            return self.eager(*args, **kwargs)


def compile_or_eager(fn: Callable, what: str, **compile_kwargs: Any) -> CompiledOrEager:
    """torch.compile(fn, fullgraph=True, **compile_kwargs), falling back to eager with one warning."""
    return CompiledOrEager(fn, what, **compile_kwargs)
