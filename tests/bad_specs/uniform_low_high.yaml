snnspec: 1
name: uniform_low_high
neurons:
  my_lif:
    parameters:
      alpha: exp(-1/10)
      v_th: {init: {dist: uniform, low: 1.5, high: 0.5}, scope: neuron}
    state:
      v: 0.0
    update:
      - v = alpha * v + I
    spike: v >= v_th
