snnspec: 1
name: init_missing_arg
neurons:
  my_lif:
    parameters:
      alpha: exp(-1/10)
      v_th: {init: {dist: normal, mean: 1.0}, scope: neuron}
    state:
      v: 0.0
    update:
      - v = alpha * v + I
    spike: v >= v_th
