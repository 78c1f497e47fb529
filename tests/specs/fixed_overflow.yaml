snnspec: 1
name: fixed_overflow
doc: >
  A leaky integrator whose membrane is declared too narrow on purpose: three inputs of 2 each drive it to
  about 12, past the 8-bit range [-8, 8) of 4 fractional bits. Saturated (and counted) by default.
neurons:
  integrator:
    parameters:
      leak: 0.5
    state:
      v: 0.0
    update:
      - v = leak * v + I
    output: v
network:
  inputs:
    x: {size: 3}
  readouts:
    acc: {model: integrator, size: 2}
  projections:
    - {from: x, to: acc, weight: {dist: constant, value: 1.0}}
  outputs:
    y: acc
quantization:
  variables:
    acc.v: {bits: 8, frac: 4}
