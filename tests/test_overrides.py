"""The TorchRL code this project's overrides copy is the code they were written against.

Each entry of `vessel_env.training.overrides.UPSTREAM` names an upstream function whose body or
formulas an override mirrors; a TorchRL upgrade that changes one fails here, naming it, so the copy
is compared with the new upstream before the project moves to it.
"""

from __future__ import annotations

import hashlib
import importlib
import inspect

import pytest

from vessel_env.training.overrides import UPSTREAM


def _resolve(qualified: str):
    parts = qualified.split(".")
    for i in range(len(parts) - 1, 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for name in parts[i:]:
            obj = getattr(obj, name)
        return obj
    raise ImportError(qualified)


@pytest.mark.parametrize("qualified", sorted(UPSTREAM))
def test_the_upstream_code_an_override_mirrors_is_unchanged(qualified):
    source = inspect.getsource(_resolve(qualified))
    assert hashlib.sha256(source.encode()).hexdigest() == UPSTREAM[qualified], (
        f"{qualified} changed upstream: compare vessel_env/training/overrides.py with it, then update UPSTREAM"
    )
