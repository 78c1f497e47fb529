snnspec: 1
name: not_an_equation
neurons:
  my_lif:
    parameters:
      alpha: exp(-1/10)
      v_th: 1.0
    state:
      v: 0.0
    update:
      - alpha * v + I
    spike: v >= v_th
