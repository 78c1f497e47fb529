snnspec: 1
name: spike_not_comparison
neurons:
  my_lif:
    parameters:
      alpha: exp(-1/10)
      v_th: 1.0
    state:
      v: 0.0
    update:
      - v = alpha * v + I
    spike: v - v_th
