snnspec: 1
name: sma_estimator_e
doc: >
  Estimator-driven SMA that estimates e: phi reads a window of the last 50 (observation, action) pairs and
  estimates the privileged vector e itself (4 numbers); phase 1's mu, frozen, maps the estimate to the
  modulators. Phase 2 regresses phi onto e (output 'target' = the input 'privileged'). Only g Kp and g Kd act
  on the robot (snnspec/sim/randomization.py): with 'env.privileged: effective' e is what the motion shows.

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
      size: 192
      activation: elu
      output_activation: tanh
      doc: phase 1's encoder, here mu(phi) -> [m_plus (128), m_minus (64)]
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
      doc: estimator phi(history) of e, in e's normalised units (RMA's adaptation-module shape)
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
    - {from: "mu[0:128]", to: plastic.m_plus}
    - {from: "mu[128:192]", to: plastic.m_minus}

  outputs:
    action: joints
    value: critic
    estimate: phi
    target: privileged
