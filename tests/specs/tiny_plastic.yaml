snnspec: 1
name: tiny_plastic
doc: >
  A tiny plastic network for gradient checks: a smooth-enough surrogate, no detached reset, and every
  decay of the rule learnable.
include: [lib/three_factor]

neurons:
  lif_check:
    parameters:
      alpha: {value: 0.8, learnable: true}
      v_th: 1.0
    state:
      v: 0.0
    update:
      - v = alpha * v + I
    spike:
      condition: v >= v_th
      surrogate: {function: sigmoid, slope: 3.0}
      detach_reset: false
  readout:
    parameters:
      beta: {value: 0.5, learnable: true}
    state:
      v: 0.0
    update:
      - v = beta * v + I
    output: v

rules:
  sma_all_learnable:
    extends: [dual_eligibility]
    parameters:
      alpha_x: {value: 0.9, learnable: true}
      gamma: {value: 0.95, learnable: true}
      scale: {value: 0.5, learnable: true}

network:
  inputs:
    x: {size: 3}
    m: {size: 7, doc: random modulators routed straight to the rule}
  populations:
    a: {model: lif_check, size: 4}
    b: {model: lif_check, size: 3}
  readouts:
    y: {model: readout, size: 2}
  projections:
    - {from: x, to: a, weight: {dist: uniform, low: 0.2, high: 1.0}}
    - {name: plastic, from: a, to: b, rule: sma_all_learnable, weight: {dist: uniform, low: 0.0, high: 0.8}}
    - {from: b, to: y}
  routes:
    - {from: "m[0:4]", to: plastic.m_plus}
    - {from: "m[4:7]", to: plastic.m_minus}
  outputs:
    y: y
