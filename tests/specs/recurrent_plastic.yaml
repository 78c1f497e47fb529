snnspec: 1
name: recurrent_plastic
doc: >
  A delayed plastic recurrent projection (a -> a, delay 1) under the dual-eligibility rule: its current is the
  previous step's spikes through W0 + dW, and the rule sees those delayed spikes as s_pre.
include: [lib/neurons, lib/three_factor]

rules:
  fast_dual:
    extends: [dual_eligibility]
    parameters:
      scale: 0.5

network:
  inputs:
    x: {size: 3}
    m: {size: 10, doc: modulators routed straight to the rule}
  populations:
    a: {model: lif, size: 5}
  readouts:
    y: {model: li, size: 2, params: {beta: 0.5}}
  projections:
    - {from: x, to: a, weight: {dist: uniform, low: 0.2, high: 1.2}}
    - {name: rec, from: a, to: a, delay: 1, rule: fast_dual, weight: {dist: uniform, low: -0.3, high: 0.6}}
    - {from: a, to: y}
  routes:
    - {from: "m[0:5]", to: rec.m_plus}
    - {from: "m[5:10]", to: rec.m_minus}
  outputs:
    y: y
