snnspec: 1
network:
  inputs: [obs
  populations: {}
