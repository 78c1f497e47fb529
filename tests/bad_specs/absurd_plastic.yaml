snnspec: 1
name: absurd_plastic
include: [lib/neurons, lib/stdp]
network:
  inputs:
    obs: {size: 8}
  populations:
    h1: {model: lif, size: 20000}
    h2: {model: lif, size: 20000}
  readouts:
    out: {model: li, size: 2}
  projections:
    - {from: obs, to: h1}
    - {name: plastic, from: h1, to: h2, rule: stdp_pair}
    - {from: h2, to: out}
  outputs:
    action: out
