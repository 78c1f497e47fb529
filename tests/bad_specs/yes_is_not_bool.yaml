snnspec: 1
name: yes_is_not_bool
neurons:
  my_lif:
    parameters:
      alpha: {value: exp(-1/10), learnable: yes}
      v_th: 1.0
    state:
      v: 0.0
    update:
      - v = alpha * v + I
    spike: v >= v_th
