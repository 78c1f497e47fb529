snnspec: 1
name: triplet_stdp_events
doc: >
  examples/triplet_stdp.yaml in the event idiom: the same triplet STDP of Pfister & Gerstner (2006),
  all-to-all, visual-cortex minimal parameters, with the time constants as constants in ms, the traces as
  ODEs and the weight changes in on_pre / on_post. The step convention differs from the one-equation form in
  one respect: here the traces decay at the start of a step and a pre spike's trace increment (on_pre) is
  seen by a post spike of the same step (on_post); the one-equation form reads every trace before the step.

include: [lib/neurons]

constants:
  tau_plus: 16.8
  tau_minus: 33.7
  tau_x: 101.0
  tau_y: 125.0
  w_max: 1.0

rules:
  triplet_stdp:
    parameters:
      A2_plus: {value: 5.0e-10, learnable: true}
      A3_plus: {value: 6.2e-3, learnable: true}
      A2_minus: {value: 7.0e-3, learnable: true}
      A3_minus: {value: 2.3e-4, learnable: true}
    state:
      r1: {scope: pre}
      r2: {scope: pre}
      o1: {scope: post}
      o2: {scope: post}
    update:
      - dr1/dt = -r1 / tau_plus
      - dr2/dt = -r2 / tau_x
      - do1/dt = -o1 / tau_minus
      - do2/dt = -o2 / tau_y
    on_pre:
      - W = clip(W - o1 * (A2_minus + A3_minus * r2), -w_max, w_max)
      - r1 += 1
      - r2 += 1
    on_post:
      - W = clip(W + r1 * (A2_plus + A3_plus * o2), -w_max, w_max)
      - o1 += 1
      - o2 += 1

network:
  inputs:
    x: {size: 20, doc: input currents}
  populations:
    a: {model: lif, size: 50}
    b: {model: lif, size: 10}
  readouts:
    y: {model: li, size: 2, params: {beta: 0.9}}
  projections:
    - {from: x, to: a, weight: {dist: uniform, low: 0.0, high: 0.5}}
    - {name: plastic, from: a, to: b, rule: triplet_stdp}
    - {from: b, to: y}
  outputs:
    out: y
