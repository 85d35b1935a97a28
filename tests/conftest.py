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


@pytest.fixture(autouse=True, scope="module")
def _fresh_dynamo_per_module():
    """Each test module starts with an empty torch.compile cache: the compiled control step recompiles
    once per configuration (vessel, path kind, observation), and the modules together compile more
    configurations than dynamo's per-code-object recompile limit (8) allows one process."""
    torch._dynamo.reset()
    yield
