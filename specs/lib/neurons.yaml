snnspec: 1
name: neurons
doc: >
  Discrete-time neuron models of the standard library. Each step runs `update` in order, then tests
  `spike.condition` and resets. `I` is the summed synaptic input of the step.

neurons:
  lif:
    doc: >
      Leaky integrate-and-fire (the paper's policy neuron): v <- alpha * v + I; spike when v >= v_th,
      then v <- v - v_th (reset by subtraction). alpha = exp(-1/10).
    parameters:
      alpha: {value: exp(-1/10), doc: membrane decay per step}
      v_th: {value: 1.0, doc: firing threshold}
    state:
      v: {init: 0.0, doc: membrane potential}
    update:
      - v = alpha * v + I
    spike:
      condition: v >= v_th
      reset: subtract
      surrogate: {function: fast_sigmoid, slope: 25.0}

  lif_zero_reset:
    doc: LIF that resets to 0 instead of subtracting the threshold.
    parameters:
      alpha: exp(-1/10)
      v_th: 1.0
    state:
      v: 0.0
    update:
      - v = alpha * v + I
    spike:
      condition: v >= v_th
      reset: to_value
      value: 0.0

  li:
    doc: >
      Non-spiking leaky integrator, the readout of joint targets: v <- beta * v + I; emits v.
      beta = 0 gives a plain linear readout of this step's input.
    parameters:
      beta: {value: 0.0, doc: leak of the readout; 0 means no memory}
    state:
      v: 0.0
    update:
      - v = beta * v + I
    output: v
