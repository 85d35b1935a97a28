from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from tensordict.nn import TensorDictModule

# one torch thread per test process: `make test` runs one pytest-xdist worker per core
torch.set_num_threads(1)

MSS_REFS = Path(__file__).parent / "data" / "mss"
STATE_COLUMNS = ("u_mps", "v_mps", "r_radps", "x_m", "y_m", "psi_rad", "delta_rad")


def load_reference(name: str) -> np.ndarray:
    """A reference CSV of MSS mariner.m output as a structured array."""
    return np.genfromtxt(MSS_REFS / name, delimiter=",", names=True)


def constant_policy(ui: float) -> TensorDictModule:
    """A TensorDict policy holding the rudder command ui (rad)."""
    return TensorDictModule(
        lambda obs: torch.full((*obs.shape[:-1], 1), ui, dtype=obs.dtype, device=obs.device),
        in_keys=["observation"],
        out_keys=["action"],
    )


def pytest_collection_modifyitems(config, items):
    if torch.cuda.is_available():
        return
    skip = pytest.mark.skip(reason="needs CUDA")
    for item in items:
        if "gpu" in item.keywords:
            item.add_marker(skip)


def pytest_configure(config):
    """One dynamo cache per test process, shared by its modules: a graph that one module compiled (the
    default control step, the collection step, an agent's update) is found again by the next module
    that builds the same configuration, instead of being traced and compiled once per module. The
    modules together compile more configurations of the control step than dynamo's per-code-object
    recompile limit (8) allows, so a test process keeps up to 64 (tests/test_collection.py patches the
    limit itself where it tests the fallback at the limit)."""
    torch._dynamo.config.recompile_limit = 64
