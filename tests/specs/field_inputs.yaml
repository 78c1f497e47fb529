snnspec: 1
name: field_inputs
doc: >
  Field connectivity: the first layer reads every field of x but 'velocity', the second projection from x
  only 'command'; both backends must hold the rows of the other fields at zero, and the outputs must not
  depend on them.
include: [lib/neurons]

network:
  inputs:
    x:
      size: 7
      fields:
        - {name: velocity, size: 2}
        - {name: command, size: 3}
        - {name: joints, size: 2}
  populations:
    a: {model: lif, size: 16}
  readouts:
    y: {model: li, size: 2}
  projections:
    - {from: x, to: a, weight: {dist: uniform, low: 0.0, high: 1.0}, connectivity: {kind: fields, exclude: [velocity]}}
    - {from: a, to: y}
    - {from: x, to: y, connectivity: {kind: fields, include: [command]}}
  outputs:
    y: y
