snnspec: 1
name: mlp_policy
doc: >
  The ANN actor of the paper's critic shape (48 -> 512 -> 256 -> 128 -> 12, ELU), with the same asymmetric
  critic as the spiking policies: the peer that checks the trainer's PPO before an SNN is blamed.

network:
  inputs:
    obs:
      size: 48
      doc: proprioceptive observation x(t), scaled and clipped to +-100
    privileged:
      size: 4
      doc: privileged vector e(t) of the randomised quantities (motor gain, Kp, Kd, friction)

  modules:
    actor:
      kind: mlp
      from: obs
      hidden: [512, 256, 128]
      size: 12
      activation: elu
      doc: action mean a(t)
    critic:
      kind: mlp
      from: [obs, privileged]
      hidden: [512, 256, 128]
      size: 1
      doc: value function (asymmetric critic with privileged information)

  outputs:
    action: actor
    value: critic
