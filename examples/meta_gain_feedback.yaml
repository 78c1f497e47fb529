snnspec: 1
name: meta_gain_feedback
doc: >
  examples/meta_gain.yaml with feedback: obs also carries the previous step's plant output y = g * a and the
  action a, from which a fixed network can read g off (g = y / a) -- as a quadruped's observation carries its
  velocity and its last action. The question it answers: how much is left for the plasticity to add when the
  observation already reveals the hidden parameter (benchmarks/plastic_meta_toy.py --spec ...).

include: [lib/neurons, lib/three_factor]

network:
  inputs:
    obs:
      size: 4
      doc: "the command c, a constant 1, the previous plant output y and the previous action a"
    privileged:
      size: 1
      doc: the hidden gain, normalised to [-1, 1]

  populations:
    h1: {model: lif, size: 64}
    h2: {model: lif, size: 32}

  readouts:
    out: {model: li, size: 1, doc: the action a}

  modules:
    mu:
      kind: mlp
      from: privileged
      hidden: [32]
      size: 96
      activation: elu
      output_activation: tanh
      doc: privileged encoder mu(g) -> [m_plus (64), m_minus (32)]
    critic:
      kind: mlp
      from: [obs, privileged]
      hidden: [32]
      size: 1

  projections:
    - {from: obs, to: h1, weight: {dist: kaiming_uniform, gain: 3.0}}
    - name: plastic
      from: h1
      to: h2
      rule: {name: dual_eligibility, params: {scale: 1.0e-2}}
      weight: {dist: kaiming_uniform, gain: 3.0}
    - {from: h2, to: out}

  routes:
    - {from: "mu[0:64]", to: plastic.m_plus}
    - {from: "mu[64:96]", to: plastic.m_minus}

  outputs:
    action: out
    value: critic
