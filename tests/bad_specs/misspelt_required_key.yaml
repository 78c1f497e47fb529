snnspec: 1
name: misspelt_required_key
include: [lib/neurons]
network:
  inputs: {x: {size: 2}}
  readouts: {y: {model: li, size: 2}}
  projections:
    - form: x
      to: y
  outputz: {y: y}
