snnspec: 1
name: assign_to_parameter
neurons:
  my_lif:
    parameters:
      alpha: exp(-1/10)
      v_th: 1.0
    state:
      v: 0.0
    update:
      - v = alpha * v + I
      - alpha = 0.5 * alpha
    spike: v >= v_th
