snnspec: 1
name: decaying_plastic
doc: >
  A modulated Hebbian rule whose plastic part decays back to the episode's starting weight W0:
  W <- W + lr * M_j * s_pre_i * s_post_j - decay * (W - W0), i.e. dW <- (1 - decay) dW + lr M s_pre s_post.
include: [lib/neurons]

rules:
  hebb_decay:
    parameters:
      lr: {value: 0.2, learnable: true}
      decay: {value: 0.1, learnable: true}
    modulators:
      M: {index: post}
    update:
      - W = W + lr * M * s_pre * s_post - decay * (W - W0)

network:
  inputs:
    x: {size: 3}
    m: {size: 4, doc: "the modulator, routed straight to the rule"}
  populations:
    a: {model: lif, size: 5}
    b: {model: lif, size: 4}
  readouts:
    y: {model: li, size: 2, params: {beta: 0.5}}
  projections:
    - {from: x, to: a, weight: {dist: uniform, low: 0.2, high: 1.2}}
    - {name: plastic, from: a, to: b, rule: hebb_decay, weight: {dist: uniform, low: 0.0, high: 0.8}}
    - {from: b, to: y}
  routes:
    - {from: m, to: plastic.M}
  outputs:
    y: y
