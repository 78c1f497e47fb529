snnspec: 1
name: meta_gain
doc: >
  The smallest SMA: a task that only plasticity can solve, for checking that meta-learning through the
  plastic synapses works (benchmarks/plastic_meta_toy.py). Each robot's plant multiplies the action by a
  hidden gain g (y = g * a, g ~ U(0.5, 1.5)); the command c arrives on `obs`, g only on `privileged`, and the
  privileged encoder mu(g) reaches the network through the modulators of the plastic projection alone --
  so with dW = 0 the best the network can do is one mapping c -> a for every g, and any better tracking is
  the plasticity's. (examples/meta_gain_feedback.yaml adds the previous output and action to obs.) The plastic projection uses SMA's rule (the library's dual_eligibility) at scale 1e-2.

include: [lib/neurons, lib/three_factor]

network:
  inputs:
    obs:
      size: 2
      doc: "the command c and a constant 1"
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
