"""Field connectivity (``connectivity: {kind: fields, include | exclude: [...]}``): a projection reads only
some named fields of its input; both backends hold the other rows of W at zero, and nothing downstream
depends on those fields — not the outputs, not the gradients."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import snnspec
from snnspec.ir.build import build_ir

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "tests/specs/field_inputs.yaml"


def test_the_ir_keeps_the_rows_of_the_named_fields() -> None:
    ir = build_ir(str(SPEC))
    edges = {e.name: e for e in ir.projections()}
    assert edges["x_a"].rows == [2, 3, 4, 5, 6] and edges["x_a"].masked  # all but 'velocity' (rows 0-1)
    assert edges["x_y"].rows == [2, 3, 4] and edges["x_y"].density == pytest.approx(3 / 7)  # 'command' only
    assert edges["a_y"].rows is None and not edges["a_y"].masked
    assert edges["x_a"].to_dict()["rows"] == [2, 3, 4, 5, 6]


def _inputs(T: int, B: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).normal(size=(T, B, 7))


@pytest.mark.parametrize("backend", ["torch", "fixed"])
def test_outputs_do_not_depend_on_excluded_fields(backend: str) -> None:
    torch = pytest.importorskip("torch")
    x = _inputs(20, 4, 0)
    x2 = x.copy()
    x2[..., 0:2] += 5.0  # 'velocity': read by no projection
    x3 = x.copy()
    x3[..., 5:7] += 5.0  # 'joints': read by x -> a
    if backend == "torch":
        net = snnspec.load(SPEC, backend="torch", dtype=torch.float64, seed=3)
        run = lambda v: net.run({"x": torch.tensor(v)}, net.init_state(4))[0]["y"].detach().numpy()  # noqa: E731
    else:
        net = snnspec.load(SPEC, backend="fixed", mode="float", seed=3)
        run = lambda v: net.run({"x": v}, net.init_state(4))[0]["y"]  # noqa: E731
    y, y2, y3 = run(x), run(x2), run(x3)
    assert np.array_equal(y, y2)
    assert not np.allclose(y, y3)


def test_masked_rows_stay_zero_after_training() -> None:
    """The mask applies at every forward: a gradient step on W leaves the excluded rows without effect."""
    torch = pytest.importorskip("torch")
    net = snnspec.load(SPEC, backend="torch", dtype=torch.float64, seed=3, surrogate="smooth")
    x = torch.tensor(_inputs(10, 3, 1))
    opt = torch.optim.SGD(net.parameters(), lr=0.5)
    for _ in range(3):
        out, _ = net.run({"x": x}, net.init_state(3))
        opt.zero_grad()
        out["y"].square().mean().backward()
        opt.step()
    W = net.tensors()
    assert torch.count_nonzero(W["x_a__W"][0:2]) == 0 and torch.count_nonzero(W["x_y__W"][[0, 1, 5, 6]]) == 0
    assert torch.count_nonzero(W["x_y__W"][2:5]) > 0


def test_the_graph_says_how_many_rows_connect() -> None:
    from snnspec.ir.export import to_dot

    dot = to_dot(build_ir(str(SPEC)))
    assert "x_a\\n7×16\\n5 of 7 rows" in dot and "x_y\\n7×2\\n3 of 7 rows" in dot
