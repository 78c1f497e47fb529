snnspec: 1
name: sma_blind_nonplastic
doc: >
  The non-adaptive baseline without the trunk velocity: sma_nonplastic's network whose obs -> h1 synapses
  from base_lin_vel are absent (a real robot does not measure it). Where the observation lacks it, what the
  robot's motors do is worth remembering, and knowing e is worth something (docs/training.md, section 3,
  "Without base_lin_vel"). The pre-training starting point of the adaptive recipe (sma_adaptive.yaml).

include: [lib/neurons]

network:
  inputs:
    obs:
      size: 48
      doc: proprioceptive observation x(t), scaled and clipped to +-100
      fields:
        - {name: base_lin_vel, size: 3, scale: 2.0}
        - {name: base_ang_vel, size: 3, scale: 0.25}
        - {name: projected_gravity, size: 3}
        - {name: commands, size: 3, doc: "vx, vy, yaw rate"}
        - {name: dof_pos, size: 12, doc: joint position minus default}
        - {name: dof_vel, size: 12, scale: 0.05}
        - {name: actions, size: 12, doc: "last action a(t-1)"}
    privileged:
      size: 4
      doc: privileged vector e(t) of the randomised quantities (motor gain, Kp, Kd, friction)

  populations:
    h1: {model: lif, size: 512}
    h2: {model: lif, size: 128}
    h3: {model: lif, size: 64}

  readouts:
    joints: {model: li, size: 12, doc: joint position targets a(t)}

  modules:
    critic:
      kind: mlp
      from: [obs, privileged]
      hidden: [512, 256, 128]
      size: 1
      doc: value function (asymmetric critic with privileged information)

  projections:
    # gain 3: on unit-variance observations every hidden layer fires at ~15-20 % at initialisation
    - {from: obs, to: h1, connectivity: {kind: fields, exclude: [base_lin_vel]}, weight: {dist: kaiming_uniform, gain: 3.0}}
    - {from: h1, to: h2, weight: {dist: kaiming_uniform, gain: 3.0}}
    - {from: h2, to: h3, weight: {dist: kaiming_uniform, gain: 3.0}}
    - {from: h3, to: joints}

  outputs:
    action: joints
    value: critic
