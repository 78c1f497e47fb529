snnspec: 1
name: sma_estimator_target_h1
doc: >
  Estimator-driven SMA (deployment): the modulators come from phi, which reads a window of the last 50
  (observation, action) pairs, instead of from mu(e). Phase 2 regresses phi's output onto mu's; mu stays in
  the network as the regression target (output 'target') and for the expert variant.

include: [lib/neurons, lib/three_factor]

# rules: modulated_target from lib/three_factor (the same equations and parameters)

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
    history:
      size: 60
      history: 50
      doc: window of the last 50 (observation x(t), action a(t)) pairs, oldest first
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
    mu:
      kind: mlp
      from: privileged
      hidden: [256, 128]
      size: 560
      activation: elu
      output_activation: tanh
      doc: privileged encoder mu(e) -> [m_plus (48, one per observation), m_minus (512)]
    phi:
      kind: conv_history
      from: history
      embed: 32
      convs:
        - {channels: 32, kernel: 8, stride: 4}
        - {channels: 32, kernel: 5, stride: 1}
        - {channels: 32, kernel: 5, stride: 1}
      size: 560
      output_activation: tanh
      doc: estimator phi(history) of mu's modulators (RMA's adaptation-module shape)
    critic:
      kind: mlp
      from: [obs, privileged]
      hidden: [512, 256, 128]
      size: 1
      doc: value function (asymmetric critic with privileged information)

  projections:
    # gain 3: on unit-variance observations every hidden layer fires at ~15-20 % at initialisation
    # the plastic projection is obs -> h1 here (named obs_h1, the pre-trained tensor's name)
    - name: obs_h1
      from: obs
      to: h1
      connectivity: {kind: fields, exclude: [base_lin_vel]}
      rule: modulated_target
      weight: {dist: kaiming_uniform, gain: 3.0}
    - {from: h1, to: h2, weight: {dist: kaiming_uniform, gain: 3.0}}
    - {name: plastic, from: h2, to: h3, weight: {dist: kaiming_uniform, gain: 3.0}}
    - {from: h3, to: joints}

  routes:
    - {from: "phi[0:48]", to: obs_h1.m_plus}
    - {from: "phi[48:560]", to: obs_h1.m_minus}

  outputs:
    action: joints
    value: critic
    estimate: phi
    target: mu
