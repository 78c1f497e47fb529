snnspec: 1
name: division_by_zero
neurons:
  my_lif:
    parameters:
      alpha: exp(-1/0)
      v_th: 1.0
    state:
      v: 0.0
    update:
      - v = alpha * v + I
    spike: v >= v_th
