snnspec: 1
name: reward_stdp_demo
doc: >
  Reward-modulated STDP (R-STDP, Izhikevich 2007 / Fremaux & Gerstner 2016), YAML only: pair-STDP feeds a
  per-synapse eligibility trace, and a scalar reward-prediction error per projection gates it:
    E <- gamma * E + A_plus * x_pre * s_post - A_minus * x_post * s_pre
    W <- W + lr * (R - R_bar) * E,   R_bar <- 0.99 R_bar + 0.01 R
  R arrives on an input and is routed straight to the rule's modulator; R_bar is per-projection state.
  Recurrence inside the hidden population goes through a one-step delay.

include: [lib/neurons, lib/traces]

rules:
  reward_stdp:
    extends: [linear_trace]
    parameters:
      gamma: exp(-1/50)
      A_plus: 1.0
      A_minus: 1.05
      lr: {value: 1.0e-3, learnable: true}
    modulators:
      R: {index: projection, doc: reward of this step}
    state:
      E: {scope: synapse}
      R_bar: {scope: projection, doc: running mean reward}
    update:
      - E = gamma * E + A_plus * x_pre * s_post - A_minus * x_post * s_pre
      - W = W + lr * (R - R_bar) * E
      - R_bar = 0.99 * R_bar + 0.01 * R

network:
  inputs:
    x: {size: 16}
    reward: {size: 1}
  populations:
    h: {model: lif, size: 32}
  readouts:
    q: {model: li, size: 4}
  projections:
    - {from: x, to: h}
    - {name: recurrent, from: h, to: h, delay: 1, weight: {dist: normal, mean: 0.0, std: 0.05}}
    - {name: plastic, from: h, to: q, rule: reward_stdp}
  routes:
    - {from: reward, to: plastic.R}
  outputs:
    q_values: q
