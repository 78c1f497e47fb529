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
