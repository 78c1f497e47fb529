"""GAE with the time-out bootstrap, and cutting windows into episode pieces, against hand computations."""

from __future__ import annotations

import torch

from snnspec.train.rollout import gae
from snnspec.train.trajectories import split


def test_gae_and_time_out_bootstrap_by_hand() -> None:
    # robot 0: its episode times out after step 1 (bootstrap gamma * V(s_1)); robot 1: it terminates there
    rewards = torch.tensor([[1.0, 1.0], [2.0, 2.0], [3.0, 3.0]])
    values = torch.tensor([[0.5, 0.5], [1.0, 1.0], [1.5, 1.5]])
    dones = torch.tensor([[False, False], [True, True], [False, False]])
    timeouts = torch.tensor([[False, False], [True, False], [False, False]])
    adv, ret = gae(rewards, values, dones, timeouts, torch.tensor([2.0, 2.0]), gamma=0.9, lam=0.5)
    # t = 2: delta = 3 + 0.9 * 2.0 - 1.5 = 3.3 (both robots)
    # t = 1: robot 0: r' = 2 + 0.9 * 1.0 = 2.9, no next value: 2.9 - 1.0 = 1.9; robot 1: 2 - 1 = 1.0
    # t = 0: delta = 1 + 0.9 * 1.0 - 0.5 = 1.4, A = 1.4 + 0.9 * 0.5 * A_1
    expected = torch.tensor([[1.4 + 0.45 * 1.9, 1.4 + 0.45 * 1.0], [1.9, 1.0], [3.3, 3.3]])
    assert torch.allclose(adv, expected)
    assert torch.allclose(ret, expected + values)


def test_pieces_cut_at_dones_and_round_trip() -> None:
    T, B = 5, 3
    dones = torch.zeros(T, B, dtype=torch.bool)
    dones[1, 0] = True  # robot 0: steps 0-1, then 2-4
    dones[0, 2] = dones[3, 2] = True  # robot 2: 0, 1-3, 4
    p = split(dones)
    assert p.n == 6
    assert p.robot.tolist() == [0, 0, 1, 2, 2, 2]
    assert p.first.tolist() == [True, False, True, True, False, False]
    assert p.mask.sum(0).tolist() == [2, 3, 5, 1, 3, 1]
    x = torch.arange(T * B, dtype=torch.float32).reshape(T, B, 1)
    padded = p.pad(x, fill=-1.0)
    assert padded[:, 1, 0].tolist() == [x[2, 0, 0], x[3, 0, 0], x[4, 0, 0], -1, -1]  # robot 0's second piece, from row 0
    assert torch.equal(p.unpad(padded), x)
    assert bool((padded[~p.mask] == -1).all())
