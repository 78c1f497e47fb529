snnspec: 1
name: rule_in_library_not_included
include: [lib/neurons]
network:
  inputs: {x: {size: 3}}
  populations: {a: {model: lif, size: 4}}
  readouts: {y: {model: li, size: 2}}
  projections:
    - {from: x, to: a}
    - {from: a, to: y, rule: stdp_pair}
  outputs: {y: y}
