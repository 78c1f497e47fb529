snnspec: 1
name: weight_unknown_constant
include: [lib/neurons]
constants:
  gmax: 0.5
network:
  inputs: {x: {size: 2}}
  readouts: {y: {model: li, size: 2}}
  projections:
    - {from: x, to: y, weight: {dist: uniform, low: 0, high: g_max}}
  outputs: {y: y}
