snnspec: 1
name: field_no_fields
include: [lib/neurons]
network:
  inputs:
    obs: {size: 5, fields: [{name: vel, size: 2}, {name: cmd, size: 3}]}
    priv: {size: 2}
  populations:
    h1: {model: lif, size: 8}
  readouts:
    out: {model: li, size: 2}
  projections:
    - {from: priv, to: h1, connectivity: {kind: fields, include: [cmd]}}
    - {from: obs, to: h1}
    - {from: h1, to: out}
  outputs:
    action: out
