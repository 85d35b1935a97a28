"""Path-following metrics on a hand-made rollout."""

from __future__ import annotations

import math

import pytest
import torch
from tensordict import TensorDict

from vessel_env.task.rollout import alive_mask, episode_metrics


def _rollout(y_e: torch.Tensor, delta_deg: torch.Tensor, done: torch.Tensor) -> TensorDict:
    B, T = y_e.shape
    t = torch.arange(1, T + 1, dtype=torch.float32).expand(B, T)
    reward = (y_e.abs() < 10).float()
    nxt = TensorDict(
        {
            "y_e": y_e,
            "t": t,
            "reward": reward.unsqueeze(-1),
            "done": done.unsqueeze(-1),
            "terminated": done.unsqueeze(-1),
            "ship": {"delta": torch.deg2rad(delta_deg[:, 1:])},
            "reward_terms": {"boundary": reward},
        },
        batch_size=[B, T],
    )
    return TensorDict({"t": t - 1, "ship": {"delta": torch.deg2rad(delta_deg[:, :-1])}, "next": nxt}, batch_size=[B, T])


def test_metrics_values_and_mask_after_termination():
    y_e = torch.tensor([[20.0, 5.0, 5.0, 5.0], [1.0, 2.0, 999.0, 999.0]])
    delta = torch.tensor([[0.0, 5.0, 5.0, 0.0, 0.0], [0.0, 1.0, 2.0, 50.0, 50.0]])
    done = torch.tensor([[False, False, False, True], [False, True, False, False]])
    roll = _rollout(y_e, delta, done)
    assert alive_mask(roll).tolist() == [[True] * 4, [True, True, False, False]]
    m = episode_metrics(roll, settle_time=2.0)
    assert m["return"] == pytest.approx((3 + 2) / 2)
    assert m["rms_y_e"] == pytest.approx((math.sqrt((400 + 75) / 4) + math.sqrt(5 / 2)) / 2, rel=1e-5)
    assert m["final_abs_y_e"] == pytest.approx((5.0 + 2.0) / 2)
    assert m["steady_abs_y_e"] == pytest.approx((5.0 + 1.5) / 2)  # the last 2 s of each ship's episode
    assert m["rudder_total_variation"] == pytest.approx((10.0 + 2.0) / 2)
    assert m["mean_abs_delta_dot"] == pytest.approx((10.0 / 4 + 2.0 / 2) / 2)
    assert m["return_boundary"] == m["return"] and m["terminated_fraction"] == 1.0


def test_median_row_picks_the_seed_of_median_return():
    from vessel_env.study.report import median_row

    rewards = torch.tensor([[5.0, 5.0], [1.0, 0.0], [3.0, 3.0], [9.0, 9.0], [0.0, 0.0]])  # returns 10, 1, 6, 18, 0
    roll = TensorDict({"next": {"reward_terms": {"boundary": rewards}}}, batch_size=[5, 2])
    assert median_row(roll) == 2
