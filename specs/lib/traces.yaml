snnspec: 1
name: traces
doc: Synaptic activity traces, the building block of the STDP family.

rules:
  linear_trace:
    doc: >
      The paper's linear all-to-all trace of pre- and post-synaptic spikes:
      x <- alpha_x * x + beta * s, alpha_x = exp(-1/10). A fragment: extend it, do not bind it.
    parameters:
      alpha_x: {value: exp(-1/10), doc: trace decay per step}
      beta: {value: 1.0, doc: trace increment per spike}
    state:
      x_pre: {scope: pre, doc: presynaptic activity trace}
      x_post: {scope: post, doc: postsynaptic activity trace}
    update:
      - x_pre = alpha_x * x_pre + beta * s_pre
      - x_post = alpha_x * x_post + beta * s_post
