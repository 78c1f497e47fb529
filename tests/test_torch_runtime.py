"""The Torch runtime's reduction helpers against the plain formula they replace."""

from __future__ import annotations

import functools
import operator

import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from snnspec.backends.torch import runtime as rt

SCOPES = {"synapse": (3, 4, 5), "pre": (3, 4, 1), "post": (3, 1, 5), "projection": (3, 1, 1), "param": (4, 5),
          "param_pre": (4, 1), "scalar": ()}


def _tensor(scope: str, seed: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return torch.randn(SCOPES[scope], generator=g, dtype=torch.float64)


factor = st.one_of(st.sampled_from(list(SCOPES)), st.floats(-2, 2, allow_nan=False))


@settings(max_examples=200, deadline=None)
@given(factors=st.lists(factor, min_size=2, max_size=5), target=st.sampled_from(list(SCOPES)), sign=st.sampled_from([1.0, -1.0]),
       seed=st.integers(0, 10_000), repeat=st.booleans())
def test_sum_prod_and_acc_prod_equal_the_plain_reduction(factors, target, sign, seed, repeat) -> None:
    """``repeat``: factors of one scope are one tensor (``lr * lr``: the same object twice)."""
    made: dict[str, torch.Tensor] = {}
    fs = [(made.setdefault(f, _tensor(f, seed + i)) if repeat else _tensor(f, seed + i)) if isinstance(f, str) else f
          for i, f in enumerate(factors)]
    if not any(isinstance(f, torch.Tensor) for f in fs):
        fs.append(_tensor("synapse", seed))
    full = torch.broadcast_shapes(*(f.shape for f in fs if isinstance(f, torch.Tensor)))
    shape = torch.Size(SCOPES[target])
    try:  # the target must be reachable by summing the product
        torch.broadcast_shapes(full, shape)
        if len(shape) > len(full) or any(s not in (1, n) for s, n in zip(shape[::-1], full[::-1])):
            return
    except RuntimeError:
        return
    plain = rt.sum_to(functools.reduce(operator.mul, fs), shape)
    torch.testing.assert_close(rt.sum_prod(shape, *fs), plain, rtol=1e-12, atol=1e-12)
    acc = _tensor(target, seed + 99)
    torch.testing.assert_close(rt.acc_prod(acc, sign, shape, *fs), acc + sign * plain, rtol=1e-12, atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(factors=st.lists(st.sampled_from(["synapse", "pre", "post", "param", "scalar"]), min_size=1, max_size=4),
       monomials=st.integers(1, 3), seed=st.integers(0, 10_000))
def test_add_prods_equals_the_sum_of_products_even_with_a_repeated_factor(factors, monomials, seed) -> None:
    """A rule's update ``Σ sign · f1 · f2 ...``; each monomial repeats one tensor object (``x * x``)."""
    made = {f: _tensor(f, seed + i) for i, f in enumerate(factors)}
    monos = [(1.0 if m % 2 == 0 else -1.0, *[made[f] for f in factors], made[factors[m % len(factors)]], 0.5)
             for m in range(monomials)]
    plain = sum(m[0] * functools.reduce(operator.mul, m[1:]) for m in monos)
    torch.testing.assert_close(rt.add_prods(*monos), plain, rtol=1e-12, atol=1e-12)


def test_narrow_linear_matches_nn_linear_and_gradcheck() -> None:
    """The narrow-input Linear is nn.Linear with another weight-gradient layout: same values, same gradients."""
    torch.manual_seed(0)
    for n_in, lead in ((4, (7, 5)), (3, (11,)), (100, (6,))):  # 100 > NARROW_IN: nn.Linear's own path
        ref = torch.nn.Linear(n_in, 9).double()
        lin = rt.Linear(n_in, 9).double()
        lin.load_state_dict(ref.state_dict())
        x = torch.randn(*lead, n_in, dtype=torch.float64, requires_grad=True)
        g = torch.randn(*lead, 9, dtype=torch.float64)
        grads = []
        for m in (ref, lin):
            y = m(x)
            grads.append(torch.autograd.grad(y, (x, m.weight, m.bias), g))
            assert torch.allclose(y, ref(x))
        for a, b in zip(*grads):
            assert torch.allclose(a, b, atol=1e-12)
    lin = rt.Linear(4, 3).double()
    x = torch.randn(6, 4, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(rt._NarrowLinearFn.apply, (x, lin.weight, lin.bias))
    assert torch.autograd.gradcheck(rt._NarrowLinearFn.apply, (x, lin.weight, None))


@settings(max_examples=200, deadline=None)
@given(shapes=st.lists(st.lists(st.sampled_from([1, 2, 3]), max_size=4), min_size=1, max_size=4))
def test_bshape_equals_torch_broadcast_shapes(shapes) -> None:
    try:
        want = tuple(torch.broadcast_shapes(*shapes))
    except RuntimeError:
        try:
            rt._bshape(*shapes)
        except RuntimeError as e:
            assert "do not broadcast" in str(e)
            return
        raise AssertionError(f"{shapes} broadcast in _bshape but not in torch")
    assert rt._bshape(*shapes) == want
