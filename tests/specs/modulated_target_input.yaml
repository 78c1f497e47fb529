snnspec: 1
name: modulated_target_input
doc: >
  The library's modulated_target rule on an input projection: the plastic part of x -> a relaxes towards
  bound_j * m_plus_i * m_minus_j, with both factors routed from one modulator input.
include: [lib/neurons, lib/three_factor]

network:
  inputs:
    x: {size: 3}
    m: {size: 7, doc: "[m_plus (3), m_minus (4)]"}
  populations:
    a: {model: lif, size: 4}
  readouts:
    y: {model: li, size: 2, params: {beta: 0.5}}
  projections:
    - {name: plastic, from: x, to: a, rule: modulated_target, weight: {dist: uniform, low: 0.2, high: 1.2}}
    - {from: a, to: y}
  routes:
    - {from: "m[0:3]", to: plastic.m_plus}
    - {from: "m[3:7]", to: plastic.m_minus}
  outputs:
    y: y
