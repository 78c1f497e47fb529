"""Where a value lives: the one table of scopes that the checker, the IR passes and every backend read.

A rule's value on a projection of ``pre`` × ``post`` synapses has one of four scopes, named by the axes of the
``[pre, post]`` weight matrix it varies along:

    scope        pre  post   shape        a value per
    projection   -    -      [1, 1]       projection
    pre          x    -      [pre, 1]     presynaptic neuron
    post         -    x      [1, post]    postsynaptic neuron
    synapse      x    x      [pre, post]  synapse

so a shape broadcasts against the weights, and an expression's scope is the union of its operands' axes (``join``:
a pre trace times a post trace is per synapse). A population's parameters are ``shared`` or per ``neuron``.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Scope:
    name: str
    pre: bool  # varies along the presynaptic axis
    post: bool  # varies along the postsynaptic axis
    words: str  # how an error message says it


RULE_SCOPES: dict[str, Scope] = {s.name: s for s in (
    Scope("projection", False, False, "one value per projection"),
    Scope("pre", True, False, "per presynaptic neuron"),
    Scope("post", False, True, "per postsynaptic neuron"),
    Scope("synapse", True, True, "per synapse"),
)}
WORDS: dict[str, str] = {**{k: s.words for k, s in RULE_SCOPES.items()},
                         "shared": "one value per population", "neuron": "per neuron"}


def of_axes(pre: bool, post: bool) -> str:
    """The rule scope that varies along exactly these axes."""
    return next(s.name for s in RULE_SCOPES.values() if (s.pre, s.post) == (bool(pre), bool(post)))


def join(a: str, b: str) -> str:
    """The least upper bound of two rule scopes (the scope of an expression combining them)."""
    sa, sb = RULE_SCOPES[a], RULE_SCOPES[b]
    return of_axes(sa.pre or sb.pre, sa.post or sb.post)


def fits(value_scope: str, target_scope: str) -> bool:
    """Whether a value of ``value_scope`` can be stored in a variable of ``target_scope`` (it broadcasts)."""
    return join(value_scope, target_scope) == target_scope


def shape(scope: str, pre: int, post: int) -> list[int]:
    """The ``[pre or 1, post or 1]`` shape of a value of ``scope`` (broadcastable against ``W``)."""
    s = RULE_SCOPES[scope]
    return [pre if s.pre else 1, post if s.post else 1]


def size(scope: str, pre: int, post: int) -> int:
    """How many numbers a value of ``scope`` holds (per sample)."""
    a, b = shape(scope, pre, post)
    return a * b


def axes(scope: str) -> tuple[bool, bool]:
    """``(pre, post)``: the axes a value of ``scope`` varies along."""
    s = RULE_SCOPES[scope]
    return s.pre, s.post


def index_letters(scope: str, batch: bool = True) -> str:
    """The index letters of a value of ``scope`` in generated loops: ``b`` (batch), ``i`` (pre), ``j`` (post)."""
    s = RULE_SCOPES[scope]
    return ("b" if batch else "") + ("i" if s.pre else "") + ("j" if s.post else "")


def flat_index(scope: str, post_size: str = "Q") -> str:
    """The offset of element (i, j) in a row-major value of ``scope`` (C source), ``post_size`` its row length."""
    s = RULE_SCOPES[scope]
    if s.pre and s.post:
        return f"i * {post_size} + j"
    return "i" if s.pre else "j" if s.post else "0"
