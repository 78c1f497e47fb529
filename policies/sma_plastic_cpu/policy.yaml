snnspec: 1
name: sma_plastic
doc: >
  The plastic SNN without SMA: the same plastic 128 -> 64 projection and rule, but m+ and m- are learned
  constants (one vector each, the same for every robot) instead of coming from mu(e).

include: [lib/neurons, lib/three_factor]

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
    modulators:
      kind: constant
      size: 192
      init: {dist: constant, value: 0.0}
      doc: learned constant modulators [m_plus (128), m_minus (64)]
    critic:
      kind: mlp
      from: [obs, privileged]
      hidden: [512, 256, 128]
      size: 1
      doc: value function (asymmetric critic with privileged information)

  projections:
    # gain 3: on unit-variance observations every hidden layer fires at ~15-20 % at initialisation
    - {from: obs, to: h1, weight: {dist: kaiming_uniform, gain: 3.0}}
    - {from: h1, to: h2, weight: {dist: kaiming_uniform, gain: 3.0}}
    - name: plastic
      from: h2
      to: h3
      rule: dual_eligibility
      weight: {dist: kaiming_uniform, gain: 3.0}
    - {from: h3, to: joints}

  routes:
    - {from: "modulators[0:128]", to: plastic.m_plus}
    - {from: "modulators[128:192]", to: plastic.m_minus}

  outputs:
    action: joints
    value: critic
