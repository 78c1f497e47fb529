"""Nodes and edges of the graph IR: tiny dataclasses with the math in the docstring (NIR-style).

The graph is a ``networkx.MultiDiGraph``; each node stores its payload under ``"ir"`` and each edge
likewise, so passes and backends read ``G.nodes[n]["ir"]``. ``to_dict`` gives the JSON form.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from snnspec.spec.check import InitDef, NeuronDef, ParamDef, RuleDef


@dataclass
class InputNode:
    """An external input ``x ∈ R^size`` per step (a window ``R^{history×size}`` when ``history`` > 1)."""

    name: str
    size: int
    history: int = 1
    fields: list[tuple[str, int, float]] = field(default_factory=list)
    kind: str = "input"
    source: dict[str, Any] | None = None  # resolved numbers (``snnspec/sources.py`` draws from it)

    @property
    def out_size(self) -> int:
        return self.size * self.history

    def to_dict(self) -> dict[str, Any]:
        d = {"kind": self.kind, "size": self.size, "history": self.history,
             "fields": [{"name": n, "size": s, "scale": c} for n, s, c in self.fields]}
        if self.source is not None:
            d["source"] = self.source
        return d


@dataclass
class PopulationNode:
    """``size`` neurons of ``model``: each step ``I = Σ_p W_pᵀ s_p (+ b_p)``, then the model's update,
    spike test ``s = H(threshold_arg)`` and reset. ``role`` is ``hidden`` or ``readout``."""

    name: str
    size: int
    model: NeuronDef
    params: dict[str, ParamDef]
    role: str = "hidden"
    kind: str = "population"

    @property
    def out_size(self) -> int:
        return self.size

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "role": self.role, "size": self.size, "model": self.model.name,
                "params": {k: p.to_dict() for k, p in self.params.items()}}


@dataclass
class ModuleNode:
    """A plain ANN module. ``mlp``: y = f_out(L_n(...f(L_1(concat(sources))))). ``conv_history``:
    per-step linear to ``embed``, 1-D convolutions over the window, linear head. ``constant``: y = f_out(c),
    c learned."""

    name: str
    module: str  # mlp | conv_history | constant
    sources: list[str]
    in_size: int
    size: int
    layers: list[tuple[int, int]]  # (fan_in, fan_out) of every dense layer
    activation: str = "identity"
    output_activation: str = "identity"
    convs: list[dict[str, int]] = field(default_factory=list)  # in, out, kernel, stride, length_out
    history: int = 1
    init: InitDef | None = None
    kind: str = "module"

    @property
    def out_size(self) -> int:
        return self.size

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"kind": self.kind, "module": self.module, "sources": self.sources,
                             "in_size": self.in_size, "size": self.size, "layers": self.layers,
                             "activation": self.activation, "output_activation": self.output_activation}
        if self.convs:
            d["convs"] = self.convs
            d["history"] = self.history
        if self.init is not None:
            d["init"] = self.init.to_dict()
        return d


@dataclass
class ModulatorNode:
    """The third factor ``name`` of the rule on ``projection``: a vector indexed by ``index``
    (pre: one per presynaptic neuron, post: one per postsynaptic neuron)."""

    name: str
    projection: str
    modulator: str
    index: str
    size: int
    kind: str = "modulator"

    @property
    def out_size(self) -> int:
        return self.size

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "projection": self.projection, "modulator": self.modulator,
                "index": self.index, "size": self.size}


@dataclass
class ProjectionEdge:
    """``I_post += Wᵀ s_pre (+ b)`` with ``W ∈ R^{pre×post}``; with ``delay`` 1, s_pre of the previous step.
    With a ``rule``, W is per sample and the rule's equations update it every step after the post population."""

    name: str
    source: str
    target: str
    pre: int
    post: int
    weight: InitDef
    bias: bool = False
    learnable: bool = True
    delay: int = 0
    density: float = 1.0  # the fraction of the pre x post synapses that exist
    mask_seed: int | None = None
    rows: list[int] | None = None  # the presynaptic rows that connect (field connectivity); None: all, or Bernoulli
    rule: RuleDef | None = None
    rule_params: dict[str, ParamDef] = field(default_factory=dict)
    index: int = 0  # position in network.projections
    kind: str = "projection"

    @property
    def plastic(self) -> bool:
        return self.rule is not None

    @property
    def masked(self) -> bool:
        """Whether a fixed mask zeroes some synapses (sparse, or only some fields of an input connect)."""
        return self.density < 1.0

    def mask_recipe(self) -> dict[str, Any]:
        """What ``initializers.connectivity_mask`` draws the mask from (the backends' META ``masks``)."""
        if self.rows is not None:
            return {"p": 1.0, "seed": 0, "rows": list(self.rows)}
        return {"p": self.density, "seed": self.mask_seed or 0}

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"kind": self.kind, "name": self.name, "pre": self.pre, "post": self.post,
                             "weight": self.weight.to_dict(), "bias": self.bias, "learnable": self.learnable,
                             "delay": self.delay, "density": self.density}
        if self.mask_seed is not None:
            d["mask_seed"] = self.mask_seed
        if self.rows is not None:
            d["rows"] = list(self.rows)
        if self.rule is not None:
            d["rule"] = self.rule.name
            d["rule_params"] = {k: p.to_dict() for k, p in self.rule_params.items()}
        return d


@dataclass
class RouteEdge:
    """``modulator = source[lo:hi]``: a slice of a module's output routed to a rule's modulator."""

    source: str
    target: str
    lo: int
    hi: int
    kind: str = "route"

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "slice": [self.lo, self.hi]}


@dataclass
class FeedEdge:
    """A module reads ``source`` (concatenated with its other sources in order); a modulator feeds the rule
    of the projection that ends at ``target``."""

    source: str
    target: str
    kind: str = "feeds"

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind}
