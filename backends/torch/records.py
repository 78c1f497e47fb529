"""The records the Torch templates print: one per generated neuron function and one per generated rule function.

``lower_neuron.neuron_context`` and ``lower_rule.rule_context`` fill them from the backend-independent programs
(``codegen.neuron_program`` / ``codegen.rule_adjoint``); ``templates/neuron.py.j2`` and ``templates/rule.py.j2``
read their fields, and the stepped group (``native_group_source``) takes the native pieces. Code fields are
already target syntax (printed by ``printer.TorchPrinter``); names are mangled.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass
class NeuronKernel:
    """One neuron model with one set of inlined constants (a "variant"): ``neuron_<name>``'s autograd Function.

    The window's forward runs ``forward_window`` for k = 0..T-1 with the values the backward reads written
    straight into their window buffers (``saved``; ``rolling`` starts need two slots, not T); the backward
    walks the adjoint ``chain`` from k = T-1 down, reading the window-wide ``partials`` formed once before it.
    """

    name: str  # the variant's name: the model's, with ``_2``, ``_3`` ... for further constant sets
    model: str  # the spec's model name
    doc: str
    equations: list[str]  # the spec's update lines, for the docstring
    constants: dict[str, float]  # parameters inlined as numbers
    params: list[str]  # the function's tensor parameters, in argument order
    state: list[str]  # the model's state variables
    start: list[str]  # their SSA names at the start of a step
    final: list[str]  # ... and at its end
    out: str  # the SSA name the population emits (its spikes, or a readout's value)
    spiking: bool
    strict: bool  # spike at v > theta rather than v >= theta
    surrogate: tuple[str, float]  # (kind, slope) of the spike's surrogate derivative
    uses_t: bool  # the step reads the step counter
    uses_s_det: bool  # a reset reads the detached spike
    reads_input: bool  # the backward reads the input current's window
    forward: list[dict[str, Any]]  # one step, eagerly: {"target", "code", "kind"}
    forward_window: list[str]  # one step of the window's forward, writing into the window buffers
    rolling: list[str]  # starts the backward never reads: two slots used in turn
    saved: list[str]  # values saved per step for the backward
    partials: list[dict[str, str]]  # {"name", "code"}: partial derivatives over the whole window
    chain: list[dict[str, Any]]  # the backward's per-step adjoint lines
    chain_prelude: list[str]
    chain_epilogue: list[str]
    kept: list[str]  # bars kept per step (parameter gradients read them)
    zero_starts: list[str]  # starts outside the chain: their gradient is zero
    input_in_chain: bool  # the input current has a bar
    param_grads: list[tuple[str, str | None]]  # (parameter, its gradient's code over the window, or None)
    param_partials: list[dict[str, str]]  # the partials those gradients read
    native: str | None  # the window's C (native_source.window_source), or None: the Python loop only
    native_kinds: list[int] | None  # surrogate kinds the C switches over, when it does
    program: Any  # the codegen.NeuronProgram (the stepped group prints its own C from it)
    native_info: dict[str, Any] | None  # what native_source needed, for the group; None without C


@dataclass
class RuleKernel:
    """One rule with one set of inlined constants: ``rule_<name>``'s autograd Function.

    The step maps ``inputs`` (the rule states' starts and ``dW__0``, W0, s_pre, s_post, t, the modulators, the
    non-constant parameters) to ``final`` (the states after it, then the new weight); the backward runs the
    ``adjoint`` lines from the seeds (``seed_finals``) with ``recompute``'d forward values and the
    ``saved_outputs``.
    """

    name: str
    doc: str
    equations: list[str]
    constants: dict[str, float]
    pre: int  # projection sizes
    post: int
    state: list[str]
    start: list[str]
    final: list[str]
    modulators: list[str]
    params: list[str]
    inputs: list[str]  # the Function's inputs, printed
    n_inputs: int
    forward: list[dict[str, str]]  # {"target", "code"}: the step as sums of products
    adjoint: list[dict[str, str]]  # {"target", "code"}: bar contributions
    recompute: list[dict[str, str]]  # forward values the backward recomputes
    saved_outputs: list[str]  # finals the backward reads (saved)
    seed_finals: list[tuple[str, int, str]]  # (final, its position, the start it seeds like)
    grads: list[str]  # per input: its gradient's code (guarded by needs_input_grad), or "None"
    grads_plain: list[str]  # the same, unguarded
    out_scopes: list[str]  # index letters of every final over (b, i, j), for the C
    native: str | None  # the forward (and backward) C, or None: the Python only
    native_bwd: dict[str, Any] | None  # how the C backward's arguments map onto inputs and finals
    native_parts: Any  # the codegen.RuleAdjoint the stepped group prints its own C from; None without C
