snnspec: 1
name: absurd_size
include: [lib/neurons]
network:
  inputs:
    obs: {size: 8}
  populations:
    h1: {model: lif, size: 2000000}
    h2: {model: lif, size: 3000000}
  readouts:
    out: {model: li, size: 2}
  projections:
    - {from: obs, to: h1}
    - {from: h1, to: h2}
    - {from: h2, to: out}
  outputs:
    action: out
