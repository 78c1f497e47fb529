snnspec: 1
name: fixed_bad_storage
doc: A 40-bit membrane in an int32 container is a located error.
include: [lib/neurons]
network:
  inputs:
    x: {size: 2}
  populations:
    h: {model: lif, size: 3}
  projections:
    - {from: x, to: h}
  outputs:
    s: h
quantization:
  membrane: {bits: 40, frac: 16, storage: int32}
