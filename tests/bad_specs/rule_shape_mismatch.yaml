snnspec: 1
name: rule_shape_mismatch
rules:
  my_rule:
    parameters:
      decay: 0.9
      lr: {value: 1.0e-3, scope: synapse}
    state:
      x_pre: {scope: pre}
      x_post: {scope: post}
      E: {scope: synapse}
    modulators:
      M: {index: post}
    update:
      - x_pre = decay * x_pre + E
      - x_post = decay * x_post + s_post
      - E = decay * E + lr * x_pre * s_post
      - W = W + M * E
