snnspec: 1
name: coba_stdp
doc: >
  The tutorial model of docs/spec-language.md, written the way Brian2 and NESTML users write models: a
  conductance-based LIF neuron as ODEs, additive pair STDP with on_pre / on_post events, shared constants in
  physical units (ms, mV) and Poisson inputs, so that the spec runs on its own (snnspec run).

include: [lib/neurons]

constants:
  taum: 20.0          # membrane time constant (ms)
  taue: 5.0           # excitatory conductance decay (ms)
  Ee: 0.0             # excitatory reversal potential (mV)
  El: -74.0           # leak reversal (mV)
  vt: -54.0           # threshold (mV)
  vr: -60.0           # reset (mV)
  taupre: 20.0        # STDP trace time constants (ms)
  taupost: 20.0
  gmax: 0.01          # the largest synaptic weight (conductance jump, relative to the leak)
  dApre: 0.01 * gmax
  dApost: -1.05 * dApre

neurons:
  coba_lif:
    method: euler                       # runs in fixed point too (exact would need exp of a conductance)
    state: {v: -60.0, ge: 0.0}
    update:
      - dge/dt = -ge / taue
      - ge += I                         # a presynaptic spike raises the conductance by its weight
      - dv/dt = (ge * (Ee - v) + El - v) / taum
    spike: {condition: v > vt, reset: to_value, value: vr}

rules:
  stdp_additive:
    doc: Song, Miller & Abbott (2000) additive STDP, bounded in [0, gmax].
    state:
      Apre: {scope: pre}
      Apost: {scope: post}
    update:
      - dApre/dt = -Apre / taupre       # exact: Apre <- Apre * exp(-dt / taupre)
      - dApost/dt = -Apost / taupost
    on_pre:
      - Apre += dApre
      - W = clip(W + Apost, 0, gmax)
    on_post:
      - Apost += dApost
      - W = clip(W + Apre, 0, gmax)

network:
  dt: 0.1
  inputs:
    poisson: {size: 1000, source: {poisson: {rate: 15, seed: 1}}}
  populations:
    exc: {model: coba_lif, size: 20}
  readouts:
    rate: {model: li, size: 1, params: {beta: 0.999}}
  projections:
    - {name: syn, from: poisson, to: exc, rule: stdp_additive, weight: {dist: uniform, low: 0, high: gmax}, bias: false}
    - {from: exc, to: rate, weight: {dist: constant, value: 0.05}, learnable: false}
  outputs:
    rate: rate

quantization:                           # for -b fixed: STDP steps of 1e-4 need more than the default 8 fraction bits
  constant: {bits: 16}                  # decays exp(-dt/20) to 0.01 % instead of 2 %
  variables:
    syn.Apre: {bits: 24, frac: 20}
    syn.Apost: {bits: 24, frac: 20}
