snnspec: 1
name: triplet_stdp_demo
doc: >
  A rule the standard library does not have, written as YAML only: the triplet STDP of Pfister & Gerstner
  (2006), all-to-all, with the visual-cortex minimal parameters (one step = 1 ms). Two presynaptic traces
  r1 (tau_plus) and r2 (tau_x), two postsynaptic traces o1 (tau_minus) and o2 (tau_y):
    on a post spike  W += r1 * (A2_plus + A3_plus * o2)
    on a pre spike   W -= o1 * (A2_minus + A3_minus * r2)
  with the traces read before this step's spikes are added (the "epsilon before" of the paper).

include: [lib/neurons]

rules:
  triplet_stdp:
    parameters:
      decay_plus: {value: exp(-1/16.8), doc: "tau_plus = 16.8 ms"}
      decay_minus: {value: exp(-1/33.7), doc: "tau_minus = 33.7 ms"}
      decay_x: {value: exp(-1/101), doc: "tau_x = 101 ms"}
      decay_y: {value: exp(-1/125), doc: "tau_y = 125 ms"}
      A2_plus: {value: 5.0e-10, learnable: true}
      A3_plus: {value: 6.2e-3, learnable: true}
      A2_minus: {value: 7.0e-3, learnable: true}
      A3_minus: {value: 2.3e-4, learnable: true}
      w_max: 1.0
    state:
      r1: {scope: pre}
      r2: {scope: pre}
      o1: {scope: post}
      o2: {scope: post}
    update:
      - W = clip(W + s_post * r1 * (A2_plus + A3_plus * o2) - s_pre * o1 * (A2_minus + A3_minus * r2), -w_max, w_max)
      - r1 = decay_plus * r1 + s_pre
      - r2 = decay_x * r2 + s_pre
      - o1 = decay_minus * o1 + s_post
      - o2 = decay_y * o2 + s_post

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
