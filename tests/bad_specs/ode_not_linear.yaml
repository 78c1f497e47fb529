snnspec: 1
name: ode_not_linear
neurons:
  quadratic:
    parameters: {tau: 10.0}
    state: {v: 0.0}
    update:
      - dv/dt = (v * v - v) / tau + I
    spike: v >= 1.0
