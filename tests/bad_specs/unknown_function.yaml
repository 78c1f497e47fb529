snnspec: 1
name: unknown_function
neurons:
  my_lif:
    parameters:
      alpha: exp(-1/10)
      v_th: 1.0
    state:
      v: 0.0
    update:
      - v = alpha * v + expp(I)
    spike: v >= v_th
