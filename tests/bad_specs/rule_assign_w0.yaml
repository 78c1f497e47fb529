snnspec: 1
name: rule_assign_w0
rules:
  my_rule:
    parameters:
      decay: 0.1
    modulators:
      M: {index: post}
    update:
      - W = W + M * s_pre * s_post
      - W0 = W
