snnspec: 1
name: eligibility
include: [traces]

rules:
  dual_eligibility_traces:
    doc: >
      Two eligibility traces per synapse, one for the LTP and one for the LTD half of pair STDP:
      E_plus <- gamma * E_plus + lr * x_pre * s_post, E_minus <- gamma * E_minus - lr * x_post * s_pre,
      gamma = exp(-1/200), per-synapse learnable rate lr ~ U(0, 1) * 1e-3. E_minus carries the sign of
      depression, so the three-factor update can add both. A fragment: it never writes W.
    extends: [linear_trace]
    parameters:
      gamma: {value: exp(-1/200), doc: eligibility decay per step}
      lr:
        scope: synapse
        init: {dist: uniform, low: 0.0, high: 1.0, scale: 1.0e-3}
        learnable: true
        doc: per-synapse trace learning rate
    state:
      E_plus: {scope: synapse, doc: LTP eligibility}
      E_minus: {scope: synapse, doc: LTD eligibility}
    update:
      - E_plus = gamma * E_plus + lr * x_pre * s_post
      - E_minus = gamma * E_minus - lr * x_post * s_pre
