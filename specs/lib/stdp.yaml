snnspec: 1
name: stdp
include: [traces]

rules:
  stdp_pair:
    doc: >
      Hebbian pair-based STDP: dW = A_plus * x_pre * s_post - A_minus * x_post * s_pre.
      Potentiation when the post neuron fires after pre activity, depression the other way round.
    extends: [linear_trace]
    parameters:
      A_plus: {value: 1.0e-3, learnable: true}
      A_minus: {value: 1.0e-3, learnable: true}
    update:
      - W = W + A_plus * x_pre * s_post - A_minus * x_post * s_pre
