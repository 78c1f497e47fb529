snnspec: 1
name: value_and_init
neurons:
  my_lif:
    parameters:
      alpha: exp(-1/10)
      v_th: {value: 1.0, init: {dist: uniform, low: 0.5, high: 1.5}}
    state:
      v: 0.0
    update:
      - v = alpha * v + I
    spike: v >= v_th
