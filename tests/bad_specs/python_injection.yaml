snnspec: 1
name: python_injection
neurons:
  my_lif:
    parameters:
      alpha: exp(-1/10)
      v_th: 1.0
    state:
      v: 0.0
    update:
      - v = __import__('os').system('true')
    spike: v >= v_th
