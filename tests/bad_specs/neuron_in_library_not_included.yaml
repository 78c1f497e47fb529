snnspec: 1
name: neuron_in_library_not_included
network:
  inputs: {x: {size: 3}}
  readouts: {y: {model: li, size: 2}}
  projections: [{from: x, to: y}]
  outputs: {y: y}
