"""Cutting a rollout window at episode ends, so a stateful actor re-runs each episode piece from its own start.

A window of T steps for B robots holds, per robot, the tail of one episode and perhaps further whole or
partial episodes (``done[t, b]``: robot b's episode ended at step t; its step t + 1 starts a new one). Re-running
the window with one ``model.run`` per minibatch needs every piece to start from the right state: the first piece
of robot b from the state saved at the window's start, every later piece from a fresh state. ``split``
lays the pieces side by side as the columns of a padded ``[T, n_pieces]`` batch (a piece in column k starts at
row 0), ``Pieces.pad`` / ``Pieces.unpad`` move per-step tensors between the two layouts (rsl_rl's recurrent
minibatch does the same for RNN states). Padding sits after a piece's end, so it cannot change its outputs.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor


@dataclass
class Pieces:
    """The episode pieces of a ``[T, B]`` window."""

    T: int
    B: int
    n: int  # number of pieces (columns)
    step: Tensor  # [T*B] (robot-major) row of each (b, t) in the padded layout
    column: Tensor  # [T*B] column of each (b, t)
    robot: Tensor  # [n] the robot a piece belongs to
    first: Tensor  # [n] bool: the piece starts at the window's start (else at an episode start)
    mask: Tensor  # [T, n] bool: the padded cell holds a real step

    def pad(self, x: Tensor, fill: float = 0.0) -> Tensor:
        """``[T, B, ...]`` -> ``[T, n, ...]``."""
        flat = x.transpose(0, 1).reshape(self.T * self.B, *x.shape[2:])
        out = x.new_full((self.T, self.n, *x.shape[2:]), fill)
        out[self.step, self.column] = flat
        return out

    def unpad(self, y: Tensor) -> Tensor:
        """``[T, n, ...]`` -> ``[T, B, ...]`` (inverse of ``pad`` on the real cells)."""
        flat = y[self.step, self.column]
        return flat.reshape(self.B, self.T, *y.shape[2:]).transpose(0, 1)


def split(done: Tensor) -> Pieces:
    """Pieces of a window whose episode ends are ``done`` (bool ``[T, B]``)."""
    T, B = done.shape
    d = done.to(torch.bool).t()  # [B, T]
    start = torch.zeros_like(d)
    start[:, 0] = True
    start[:, 1:] = d[:, :-1]
    flat_start = start.reshape(-1)
    column = torch.cumsum(flat_start.to(torch.int64), 0) - 1  # [B*T]
    n = int(column[-1].item()) + 1 if column.numel() else 0
    t_index = torch.arange(T, device=done.device).repeat(B)
    start_t = torch.zeros(n, dtype=torch.int64, device=done.device)
    start_t[column[flat_start]] = t_index[flat_start]
    step = t_index - start_t[column]
    robot = torch.arange(B, device=done.device).repeat_interleave(T)[flat_start]
    mask = torch.zeros(T, n, dtype=torch.bool, device=done.device)
    mask[step, column] = True
    return Pieces(T, B, n, step, column, robot, start_t == 0, mask)
