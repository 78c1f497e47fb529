snnspec: 1
name: sma_blind_estimator
doc: >
  sma_blind_target deployed: phi reads a window of the last 50 (observation, action) pairs and estimates the
  privileged vector e (4 numbers); the frozen mu of the distilled policy maps the estimate to the
  modulators. Phase 2 regresses phi onto e itself (output 'target' = the input 'privileged'). Run with
  'env.privileged: effective', the e that the motion shows (snnspec/sim/randomization.py).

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
      from: phi
      hidden: [256, 128]
      size: 560
      activation: elu
      output_activation: tanh
      doc: privileged encoder mu(phi) -> [m_plus (48, one per observation), m_minus (512)]
    phi:
      kind: conv_history
      from: history
      embed: 32
      convs:
        - {channels: 32, kernel: 8, stride: 4}
        - {channels: 32, kernel: 5, stride: 1}
        - {channels: 32, kernel: 5, stride: 1}
      size: 4
      output_activation: tanh
      doc: estimator phi(history) of e, normalised to [-1, 1] like e (RMA's adaptation-module shape)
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
    - {from: "mu[0:48]", to: obs_h1.m_plus}
    - {from: "mu[48:560]", to: obs_h1.m_minus}

  outputs:
    action: joints
    value: critic
    estimate: phi
    target: privileged
