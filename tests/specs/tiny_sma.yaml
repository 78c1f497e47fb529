snnspec: 1
name: tiny_sma
doc: >
  SMA in miniature for the A2C tests: a plastic projection whose modulators come from an encoder mu of the
  privileged input, a critic over both inputs, smooth surrogates for finite differences.
include: [lib/three_factor]

neurons:
  lif_check:
    parameters:
      alpha: 0.8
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
      beta: 0.5
    state:
      v: 0.0
    update:
      - v = beta * v + I
    output: v

rules:
  sma_fast:
    extends: [dual_eligibility]
    parameters:
      scale: 0.5

network:
  inputs:
    obs: {size: 5}
    privileged: {size: 2}
  populations:
    a: {model: lif_check, size: 4}
    b: {model: lif_check, size: 3}
  readouts:
    y: {model: readout, size: 2}
  modules:
    mu: {kind: mlp, from: privileged, hidden: [6], size: 7, activation: elu, output_activation: tanh}
    critic: {kind: mlp, from: [obs, privileged], hidden: [8], size: 1}
  projections:
    - {from: obs, to: a, weight: {dist: uniform, low: 0.2, high: 1.0}}
    - {name: plastic, from: a, to: b, rule: sma_fast, weight: {dist: uniform, low: 0.0, high: 0.8}}
    - {from: b, to: y}
  routes:
    - {from: "mu[0:4]", to: plastic.m_plus}
    - {from: "mu[4:7]", to: plastic.m_minus}
  outputs:
    action: y
    value: critic
