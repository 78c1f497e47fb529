snnspec: 1
name: history_into_projection
include: [lib/neurons, lib/three_factor]
network:
  inputs:
    obs: {size: 8, history: 10}
    priv: {size: 2}
  populations:
    h1: {model: lif, size: 16}
    h2: {model: lif, size: 8}
  readouts:
    out: {model: li, size: 2}
  modules:
    mu: {kind: mlp, from: priv, hidden: [8], size: 24}
  projections:
    - {from: obs, to: h1}
    - {name: plastic, from: h1, to: h2, rule: dual_eligibility}
    - {from: h2, to: out}
  routes:
    - {from: "mu[0:16]", to: plastic.m_plus}
    - {from: "mu[16:24]", to: plastic.m_minus}
  outputs:
    action: out
