snnspec: 1
name: sma_blind_target
doc: >
  Synaptic Motor Adaptation as it adapts here: the blind LIF policy 48 -> 512 -> 128 -> 64 -> 12 (no
  base_lin_vel) whose input projection obs -> h1 is plastic under the library's modulated_target rule. The
  neuromodulators m+ (one per observation) and m- (one per h1 neuron) come from the privileged encoder
  mu(e); dW moves towards bound_j m-_j m+_i, so e sets an input current of every h1 neuron through its
  synapses -- where the blind expert's e enters (docs/training.md, section 3, "DT1"). The names obs_h1 and
  plastic keep the pre-trained tensors' names (h2 -> h3 is not plastic here).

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
    mu:
      kind: mlp
      from: privileged
      hidden: [256, 128]
      size: 560
      activation: elu
      output_activation: tanh
      doc: privileged encoder mu(e) -> [m_plus (48, one per observation), m_minus (512)]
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
