"""The spec language as pydantic models: what a YAML spec may say, and nothing else.

Every model forbids unknown fields (a typo is an error) and is strict (``"12"`` is not a size, ``yes`` is
not a boolean). Structure lives here; meaning (names, symbols, scopes, shapes) is checked by
:mod:`snnspec.spec.check` and the IR passes. ``snnspec schema`` prints the JSON Schema of :class:`SpecFile`.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, ConfigDict, Discriminator, Field, PlainValidator, Tag, WithJsonSchema, model_validator

MAX_SIZE = 2**31 - 1
NAME_PATTERN = r"^_?[A-Za-z][A-Za-z0-9]*(_[A-Za-z0-9]+)*_?$"  # no "__": generated code uses it as a separator


def _value(v: Any) -> float | str:
    if isinstance(v, bool) or not isinstance(v, (int, float, str)):
        raise ValueError(f"expected a number or an expression string, got {_kind(v)}")
    return float(v) if isinstance(v, (int, float)) else v


def _kind(v: Any) -> str:
    return {dict: "a mapping", list: "a list", bool: "a boolean", type(None): "null"}.get(type(v), type(v).__name__)


#: a number, or a constant expression such as ``exp(-1/10)``
Value = Annotated[
    Union[float, str],
    PlainValidator(_value),
    WithJsonSchema({"anyOf": [{"type": "number"}, {"type": "string"}], "description": "number or expression"}),
]
Name = Annotated[str, Field(pattern=NAME_PATTERN)]
Size = Annotated[int, Field(gt=0, le=MAX_SIZE)]
Expr = Annotated[str, Field(min_length=1, description="an expression of the spec language")]


class Model(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, populate_by_name=True)


def _shorthand(field: str):
    """Let ``alpha: 0.9`` stand for ``alpha: {field: 0.9}``."""

    def before(cls, data: Any) -> Any:
        return data if isinstance(data, dict) else {field: data}

    return model_validator(mode="before")(classmethod(before))


# --------------------------------------------------------------------------------------------- init
class Init(Model):
    """How to draw an initial value: ``constant`` (value), ``uniform`` (low, high), ``normal`` (mean, std),
    or ``kaiming_uniform`` (U(±gain/√fan_in), the default for weights). The draw is multiplied by ``scale``."""

    dist: Literal["constant", "uniform", "normal", "kaiming_uniform"]
    value: Value | None = None
    low: Value | None = None
    high: Value | None = None
    mean: Value | None = None
    std: Value | None = None
    gain: Value | None = None
    scale: Value = 1.0

    @model_validator(mode="after")
    def _arguments(self) -> "Init":
        need = {"constant": ("value",), "uniform": ("low", "high"), "normal": ("mean", "std"), "kaiming_uniform": ()}
        allowed = set(need[self.dist]) | ({"gain"} if self.dist == "kaiming_uniform" else set())
        for name in need[self.dist]:
            if getattr(self, name) is None:
                raise ValueError(f"'{self.dist}' needs '{name}'")
        for name in ("value", "low", "high", "mean", "std", "gain"):
            if getattr(self, name) is not None and name not in allowed:
                raise ValueError(f"'{name}' does not apply to dist '{self.dist}' (it takes {', '.join(allowed) or 'no arguments'})")
        return self


InitOrValue = Annotated[Union[Init, Value], Field(union_mode="left_to_right")]


# ------------------------------------------------------------------------------------------ neurons
class NeuronParameter(Model):
    """A neuron-model parameter: one value per population (``population``) or per neuron (``neuron``)."""

    value: Value | None = None
    init: Init | None = None
    learnable: bool = False
    scope: Literal["population", "neuron"] = "population"
    doc: str = ""
    _short = _shorthand("value")


class NeuronState(Model):
    """A per-neuron state variable and its initial value."""

    init: Value = 0.0
    doc: str = ""
    _short = _shorthand("init")


class Surrogate(Model):
    """Pseudo-derivative of the spike step used by the differentiable backend."""

    function: Literal["fast_sigmoid", "atan", "superspike", "sigmoid", "triangle", "straight_through"] = "fast_sigmoid"
    slope: Annotated[float, Field(gt=0)] = 25.0
    _short = _shorthand("function")


class Spike(Model):
    """``condition`` is a comparison (``v >= v_th``); on a spike ``variable`` is reset by subtracting
    ``value`` (default: the threshold side of the condition) or set to ``value`` (default 0)."""

    condition: Expr
    reset: Literal["subtract", "to_value", "none"] = "subtract"
    variable: Name | None = None
    value: Value | None = None
    surrogate: Surrogate = Surrogate()
    detach_reset: bool = Field(True, description="no gradient through the reset (snnTorch's default)")
    _short = _shorthand("condition")


class NeuronModel(Model):
    """A discrete-time neuron: ``update`` equations run in order each step, then the spike test and reset.
    ``input`` names the summed synaptic input; ``output`` the variable a non-spiking model emits. An update
    may be a differential equation ``dv/dt = f``, discretised by ``method`` (``snnspec/expr/integrate.py``)."""

    doc: str = ""
    parameters: dict[Name, NeuronParameter] = {}
    state: dict[Name, NeuronState] = {}
    input: Name = "I"
    update: list[Expr] = Field(min_length=1)
    method: Literal["exact", "euler"] = Field("exact", description="how 'dx/dt = f' equations in update are integrated")
    spike: Spike | None = None
    output: Name | None = None


# ------------------------------------------------------------------------------------------- rules
RuleScope = Literal["projection", "pre", "post", "synapse"]


class RuleParameter(Model):
    """A rule parameter, one per projection, per pre- or post-synaptic neuron, or per synapse."""

    value: Value | None = None
    init: Init | None = None
    learnable: bool = False
    scope: RuleScope = "projection"
    doc: str = ""
    _short = _shorthand("value")


class RuleState(Model):
    """Per-sample state of a rule (traces, eligibility), reset with the episode."""

    scope: RuleScope
    init: Value = 0.0
    doc: str = ""


class Modulator(Model):
    """A third-factor input: routed from a module, indexed by the pre- or post-synaptic neuron."""

    index: RuleScope = "post"
    doc: str = ""
    _short = _shorthand("index")


class ScheduleRef(Model):
    """Use a named schedule (``schedules:`` of this spec or an included one) or write the expression."""

    use: Name | None = None
    expr: Value | None = None
    doc: str = ""

    @model_validator(mode="before")
    @classmethod
    def _short(cls, data: Any) -> Any:
        return {"expr": data} if isinstance(data, (str, int, float)) and not isinstance(data, bool) else data

    @model_validator(mode="after")
    def _one(self) -> "ScheduleRef":
        if (self.use is None) == (self.expr is None):
            raise ValueError("give exactly one of 'use' (a schedule name) or 'expr' (an expression in t)")
        return self


class Rule(Model):
    """A plasticity rule: state and equations over pre, post and synapse scopes.

    Built-in symbols: ``s_pre`` (pre), ``s_post`` (post), ``W`` (the synapse weight, assignable), ``W0`` (the
    weight W starts each episode from, read-only: ``W - W0`` is the plastic part), ``t`` (step counter from 1). ``extends`` merges other rules first (their entries, then these, by name;
    their updates, then these). Each step runs ``update``, then ``on_pre`` gated by the presynaptic spikes,
    then ``on_post`` gated by the postsynaptic ones (``x = f`` there is ``x = x + s * (f - x)``)."""

    doc: str = ""
    extends: list[Name] = []
    parameters: dict[Name, RuleParameter] = {}
    state: dict[Name, RuleState] = {}
    modulators: dict[Name, Modulator] = {}
    schedules: dict[Name, ScheduleRef] = {}
    update: list[Expr] = []
    on_pre: list[Expr] = Field([], description="statements run when the presynaptic neuron spiked this step")
    on_post: list[Expr] = Field([], description="statements run when the postsynaptic neuron spiked this step")
    method: Literal["exact", "euler"] = Field("exact", description="how 'dx/dt = f' equations in update are integrated")


class Schedule(Model):
    """A named function of the step counter ``t`` (t = 1, 2, ...), e.g. ``exp(1/t) - 1``."""

    expr: Value
    doc: str = ""
    _short = _shorthand("expr")


# ----------------------------------------------------------------------------------------- network
class InputField(Model):
    name: Name
    size: Size
    scale: float = 1.0
    doc: str = ""


class PoissonSource(Model):
    """Spikes: each input fires in a step with probability rate·dt (rate in Hz, dt in ms), independently per
    input and step (``shared``: one draw per step for all inputs, identical trains), from a counter-based
    generator seeded by ``seed``."""

    rate: Value | list[Value]
    shared: bool = False
    seed: Annotated[int, Field(ge=0, le=2**31 - 1)] = 0


class ConstantSource(Model):
    """The same value on every input, every step."""

    value: Value


class StepSource(Model):
    """``value`` on every input while start <= t·dt < stop (ms), 0 otherwise."""

    value: Value
    start: Value = 0.0
    stop: Value = float("inf")


class Source(Model):
    """What drives an input when the spec runs on its own: exactly one of poisson, constant, step."""

    poisson: PoissonSource | None = None
    constant: ConstantSource | None = None
    step: StepSource | None = None

    @model_validator(mode="after")
    def _one(self) -> "Source":
        given = [k for k in ("poisson", "constant", "step") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(f"a source is exactly one of poisson, constant, step; got {', '.join(given) or 'none'}")
        return self


class Input(Model):
    """An external input vector. ``fields`` name its parts in order (their sizes add up to ``size``);
    ``history`` > 1 makes it a window of the last ``history`` frames. With a ``source`` the network makes
    the input itself (it may still be passed, e.g. to replay recorded spikes)."""

    size: Size
    fields: list[InputField] = []
    history: Annotated[int, Field(ge=1, le=100_000)] = 1
    source: Source | None = None
    doc: str = ""


class Population(Model):
    """``size`` neurons of neuron model ``model``; ``params`` override the model's parameter values."""

    model: Name
    size: Size
    params: dict[Name, InitOrValue] = {}
    doc: str = ""


class Readout(Population):
    """A population of a non-spiking model whose output variable is read every step (e.g. joint targets)."""


class Sparse(Model):
    """Random fixed connectivity: each synapse exists with probability ``p`` (mask drawn from ``seed``)."""

    kind: Literal["sparse"] = "sparse"
    p: Annotated[float, Field(gt=0, le=1)]
    seed: int = 0


class FieldConnectivity(Model):
    """Only some named fields of the source input connect: ``include`` lists them, or ``exclude`` lists the
    ones that do not (exactly one of the two). The other presynaptic rows of W are held at 0, e.g. a policy
    that does not read ``base_lin_vel`` of the observation: ``{kind: fields, exclude: [base_lin_vel]}``."""

    kind: Literal["fields"]
    include: list[Name] | None = None
    exclude: list[Name] | None = None


def _connectivity_kind(value: Any) -> str | None:
    if isinstance(value, str):
        return "dense"
    if isinstance(value, dict):
        return value.get("kind", "sparse")  # ``{p: 0.1}`` is sparse
    return getattr(value, "kind", None)


Connectivity = Annotated[
    Union[Annotated[Literal["dense"], Tag("dense")], Annotated[Sparse, Tag("sparse")],
          Annotated[FieldConnectivity, Tag("fields")]],
    Discriminator(_connectivity_kind),
]


class RuleBinding(Model):
    """A rule bound to a projection, with per-projection parameter overrides."""

    name: Name
    params: dict[Name, InitOrValue] = {}
    _short = _shorthand("name")


class Projection(Model):
    """Synapses from ``from`` to ``to``: ``I_post += W^T s_pre`` (plus bias), optionally plastic (``rule``).
    A projection closing a cycle needs ``delay: 1`` (it then carries the previous step's output)."""

    name: Name | None = None
    source: Name = Field(alias="from")
    target: Name = Field(alias="to")
    connectivity: Connectivity = "dense"
    weight: Init = Init(dist="kaiming_uniform")
    bias: bool = False
    learnable: bool = True
    delay: Annotated[int, Field(ge=0, le=1)] = 0
    rule: RuleBinding | None = None
    doc: str = ""


Activation = Literal["identity", "relu", "elu", "tanh", "sigmoid", "leaky_relu", "softplus"]
Sources = Annotated[list[Name], Field(min_length=1)]


class _Module(Model):
    source: Sources = Field(alias="from")
    size: Size
    doc: str = ""

    @model_validator(mode="before")
    @classmethod
    def _one_source(cls, data: Any) -> Any:
        if isinstance(data, dict) and isinstance(data.get("from"), str):
            data = {**data, "from": [data["from"]]}
        return data


class MlpModule(_Module):
    """A multilayer perceptron over the concatenated (flattened) sources."""

    kind: Literal["mlp"]
    hidden: list[Size] = []
    activation: Activation = "elu"
    output_activation: Activation = "identity"


class ConvLayer(Model):
    channels: Size
    kernel: Size
    stride: Size = 1


class ConvHistoryModule(_Module):
    """RMA's adaptation module: a per-step MLP to ``embed``, 1-D convolutions over time, a linear head."""

    kind: Literal["conv_history"]
    embed: Size = 32
    convs: list[ConvLayer] = Field(min_length=1)
    activation: Activation = "relu"
    output_activation: Activation = "identity"


class ConstantModule(Model):
    """A learned vector with no inputs (e.g. modulators as learned constants)."""

    kind: Literal["constant"]
    size: Size
    init: Init = Init(dist="constant", value=0.0)
    output_activation: Activation = "identity"
    doc: str = ""


Module = Annotated[Union[MlpModule, ConvHistoryModule, ConstantModule], Field(discriminator="kind")]


class Route(Model):
    """Send a slice of a module's output to a rule's modulator: ``from: "mu[0:128]"``, ``to: "plastic.m_plus"``."""

    source: Expr = Field(alias="from")
    target: Expr = Field(alias="to")


class Network(Model):
    dt: Value = Field(1.0, description="the time step in ms, visible as 'dt' in every expression (t counts steps)")
    inputs: dict[Name, Input] = Field(min_length=1)
    populations: dict[Name, Population] = {}
    readouts: dict[Name, Readout] = {}
    modules: dict[Name, Module] = {}
    projections: list[Projection] = []
    routes: list[Route] = []
    outputs: dict[Name, Name] = Field(min_length=1)
    doc: str = ""


class SpecFile(Model):
    """One YAML spec file: a library (neurons, rules, schedules) and/or a network, plus includes."""

    snnspec: Literal[1] = Field(description="spec language version")
    name: Name | None = None
    doc: str = ""
    include: list[Annotated[str, Field(min_length=1)]] = []
    constants: dict[Name, Value] = Field(
        {}, description="named numbers usable in every expression of the spec and of the files it includes"
    )
    neurons: dict[Name, NeuronModel] = {}
    rules: dict[Name, Rule] = {}
    schedules: dict[Name, Schedule] = {}
    network: Network | None = None
    quantization: "Quantization | None" = Field(None, description="fixed-point profile (snnspec/spec/quant.py)")


from snnspec.spec.quant import Quantization  # noqa: E402  (quant.py builds on Model and Name above)

SpecFile.model_rebuild()
