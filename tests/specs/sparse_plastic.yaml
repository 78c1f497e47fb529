snnspec: 1
name: sparse_plastic
doc: >
  Sparse connectivity on a dense and a plastic projection, with an MLP modulator encoder and a constant
  module: both backends must build the same weights, masks and module parameters from the same seed.
include: [lib/neurons, lib/three_factor]

network:
  inputs:
    x: {size: 6}
    priv: {size: 3}
  populations:
    a: {model: lif, size: 16}
    b: {model: lif, size: 12}
  readouts:
    y: {model: li, size: 2}
  modules:
    mu: {kind: mlp, from: priv, hidden: [8], size: 16, activation: elu, output_activation: tanh}
    c: {kind: constant, size: 12, init: {dist: uniform, low: -0.5, high: 0.5}}
  projections:
    - {from: x, to: a, weight: {dist: uniform, low: 0.0, high: 1.0}, connectivity: {kind: sparse, p: 0.5, seed: 3}}
    - name: plastic
      from: a
      to: b
      rule: dual_eligibility
      weight: {dist: normal, mean: 0.1, std: 0.3}
      connectivity: {kind: sparse, p: 0.4, seed: 7}
    - {from: b, to: y}
  routes:
    - {from: "mu[0:16]", to: plastic.m_plus}
    - {from: "c[0:12]", to: plastic.m_minus}
  outputs:
    y: y
