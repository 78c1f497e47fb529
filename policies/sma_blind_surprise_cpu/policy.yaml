snnspec: 1
name: sma
doc: >
  Synaptic Motor Adaptation (Schmidgall & Hays): an LIF policy 48 -> 512 -> 128 -> 64 -> 12 whose
  128 -> 64 projection is plastic under the dual-eligibility three-factor rule. The modulators m+ (one per
  presynaptic neuron) and m- (one per postsynaptic neuron) come from the privileged encoder mu(e).

include: [lib/neurons, lib/three_factor]

rules:
  dual_eligibility_surprise:
    extends: [dual_eligibility_traces]        # the traces only; this rule writes W itself
    parameters:
      scale: {value: 1.0e-2}
      bound: {value: 1.0e-2}
      gain: {value: 1.0, learnable: true}       # surprise -> learning rate
      rho: {value: exp(-1/50)}                  # the modulators' low-pass, 50 network steps
    modulators: {m_plus: {index: pre}, m_minus: {index: post}}
    state: {mp_slow: {scope: pre}, mm_slow: {scope: post}}
    schedules: {eta: {use: stabilisation}}      # the paper's exp(1/t) - 1, no floor
    update:
      - W = W + scale * (eta + gain * (abs(m_plus - mp_slow) + abs(m_minus - mm_slow))) * (m_plus * E_plus + m_minus * E_minus)
      - W = W0 + clip(W - W0, -bound, bound)
      - mp_slow = rho * mp_slow + (1 - rho) * m_plus
      - mm_slow = rho * mm_slow + (1 - rho) * m_minus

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
      size: 192
      activation: elu
      output_activation: tanh
      doc: privileged encoder mu(e) -> [m_plus (128), m_minus (64)]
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
    - name: plastic
      from: h2
      to: h3
      rule: dual_eligibility_surprise
      weight: {dist: kaiming_uniform, gain: 3.0}
    - {from: h3, to: joints}

  routes:
    - {from: "mu[0:128]", to: plastic.m_plus}
    - {from: "mu[128:192]", to: plastic.m_minus}

  outputs:
    action: joints
    value: critic
