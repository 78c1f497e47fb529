snnspec: 1
name: three_factor
include: [eligibility, schedules]

rules:
  dual_eligibility:
    doc: >
      The SMA three-factor rule: W <- W + scale * eta(t) * (m_plus_i * E_plus_ij + m_minus_j * E_minus_ij),
      with m_plus per presynaptic neuron i and m_minus per postsynaptic neuron j (the paper's equation;
      its text also writes m_plus,j: set `index: post` on m_plus for that reading), update scale 1e-3 and the
      stabilisation schedule eta(t) = exp(1/t) - 1.
    extends: [dual_eligibility_traces]
    parameters:
      scale: {value: 1.0e-3, doc: plastic weight update scale}
    modulators:
      m_plus: {index: pre, doc: LTP neuromodulator}
      m_minus: {index: post, doc: LTD neuromodulator}
    schedules:
      eta: {use: stabilisation}
    update:
      - W = W + scale * eta * (m_plus * E_plus + m_minus * E_minus)

  three_factor_single:
    doc: >
      Classic three-factor learning with one eligibility trace and one neuromodulator per post neuron:
      E <- gamma * E + lr * x_pre * x_post, W <- W + M_j * E.
    extends: [linear_trace]
    parameters:
      gamma: exp(-1/200)
      lr: {value: 1.0e-3, learnable: true}
    modulators:
      M: {index: post}
    state:
      E: {scope: synapse}
    update:
      - E = gamma * E + lr * x_pre * x_post
      - W = W + M * E

  modulated_target:
    doc: >
      Neuromodulated synaptic change without a Hebbian factor: the plastic part D = W - W0 relaxes towards a
      target the modulators set, D <- (1 - k_j) D + k_j * bound_j * m_plus_i * m_minus_j, with the rate
      k_j = clip(kr_j, 0, 1) and the bound per postsynaptic neuron, both learnable (0.12, about 8 steps, and
      0.1 at the start); |D| <= bound_j while |m| <= 1 (tanh modulators). On an input projection that carries
      a near-constant input (projected gravity, the command) it gives every postsynaptic neuron its own
      e-dependent input current, as a direct projection of e would (docs/training.md, "DT1").
    parameters:
      bound: {value: 0.1, scope: post, learnable: true, doc: the target's scale per postsynaptic neuron}
      kr: {value: 0.12, scope: post, learnable: true, doc: "relaxation rate per step, clipped to [0, 1]"}
    modulators:
      m_plus: {index: pre, doc: presynaptic factor of the target}
      m_minus: {index: post, doc: postsynaptic factor of the target}
    update:
      - W = W0 + (1 - clip(kr, 0, 1)) * (W - W0) + clip(kr, 0, 1) * bound * m_plus * m_minus
