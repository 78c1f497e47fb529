snnspec: 1
name: dt_not_positive
include: [lib/neurons]
network:
  dt: 0
  inputs: {x: {size: 2}}
  readouts: {y: {model: li, size: 2}}
  projections: [{from: x, to: y}]
  outputs: {y: y}
