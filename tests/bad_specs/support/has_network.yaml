snnspec: 1
name: has_network
network:
  inputs: {x: {size: 1}}
  outputs: {y: x}
