"""Wrong inputs, states and reset masks get the same readable errors from every backend's model API."""

from __future__ import annotations

import re

import numpy as np
import pytest

import snnspec
from conftest import SPECS

torch = pytest.importorskip("torch")

TARGETS = {
    "torch": dict(backend="torch"),
    "fixed-numpy": dict(backend="fixed"),
    "fixed-torch": dict(backend="fixed", array="torch"),
    "fixed-qat": dict(backend="fixed", array="qat"),
}


def _random(target: str):
    """``r(*shape)``: random inputs of the array type the target takes."""
    if target == "fixed-numpy":
        rng = np.random.default_rng(0)
        return lambda *shape: rng.standard_normal(shape)
    dtype = torch.float32 if target == "torch" else torch.float64
    return lambda *shape: torch.randn(*shape, dtype=dtype)


@pytest.fixture(scope="module", params=list(TARGETS))
def target(request):
    return request.param, snnspec.load(SPECS / "sma.yaml", **TARGETS[request.param]), _random(request.param)


def _raises(kind, text: str, fn) -> None:
    with pytest.raises(kind, match=re.escape(text)):
        fn()


def test_bad_inputs_and_states_are_named(target) -> None:
    name, model, r = target
    state = model.init_state(3)
    win = {"obs": r(2, 3, 48), "privileged": r(2, 3, 4)}
    _raises(ValueError, "input 'obs' has shape (2, 3, 47); a window's inputs are [T, B, 48]",
            lambda: model.run({**win, "obs": r(2, 3, 47)}, state))
    _raises(ValueError, "input 'obs' has shape (3, 48); a window's inputs are [T, B, 48] (run() for a window, step() for one step)",
            lambda: model.run({k: v[0] for k, v in win.items()}, state))
    _raises(ValueError, "input 'obs' has shape (2, 3, 48); a step's inputs are [B, 48] (run() for a window, step() for one step)",
            lambda: model.step(win, state))
    _raises(ValueError, "the inputs of a window are [T, B, ...] with one T and one B",
            lambda: model.run({**win, "privileged": r(4, 3, 4)}, state))
    _raises(ValueError, "an empty window: the inputs have T = 0 steps", lambda: model.run({k: v[:0] for k, v in win.items()}, state))
    _raises(ValueError, "the state holds 3 samples ('h1__v') but the inputs 5; make it with init_state(5)",
            lambda: model.run({"obs": r(2, 5, 48), "privileged": r(2, 5, 4)}, state))
    _raises(KeyError, "the state lacks ['h1__v']: make it with init_state(3)",
            lambda: model.run(win, {k: v for k, v in state.items() if k != "h1__v"}))
    _raises(ValueError, "reset_rows wants done as a bool [B] mask of the state's B = [3] rows; got shape (2,)",
            lambda: model.reset_rows(state, [True, False]))
    _raises(KeyError, "privileged", lambda: model.run({"obs": win["obs"]}, state))
    out, _ = model.run({**win, "history": r(2, 3, 10, 60)}, state)  # an input the network does not read: ignored
    assert tuple(out["action"].shape) == (2, 3, 12)
    assert tuple(model.reset_rows(state, [True, False, True])["h1__v"].shape) == (3, 512)
