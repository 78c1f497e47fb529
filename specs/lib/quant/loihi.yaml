snnspec: 1
name: loihi
doc: >
  The default quantisation profile, modelled on Loihi-class hardware (Lava's bit-accurate LIF): 8-bit
  weights with a shared exponent per projection, 24-bit membrane, 16-bit input, 12-bit decay constants,
  traces of 7 integer + 8 fractional bits. The membrane keeps 16 of its 24 bits fractional (range +-128):
  with 12, spike agreement with float on SMA drops to about 98 %. Plastic weights and eligibility traces
  keep 24 bits: the SMA rule's updates (about 1e-5 per step) would vanish in 8 bits without stochastic
  rounding. See docs/fixed-backend.md.

quantization:
  rounding: nearest          # floor | nearest | stochastic
  overflow: saturate         # saturate | wrap | error
  seed: 0                    # of the counter-based generator (stochastic rounding)
  t_max: 10000               # schedules in t are tabulated for t = 1..t_max, held beyond
  input:          {bits: 16, frac: 8, storage: int16}
  weight:         {bits: 8, storage: int8}               # shared exponent per projection
  plastic_weight: {bits: 24, frac: 20, storage: int32}
  membrane:       {bits: 24, frac: 16, storage: int32}
  current:        {bits: 24, frac: 16, storage: int32}   # the summed synaptic input of a population
  trace:          {bits: 16, frac: 8, storage: int16}    # pre/post (and per-projection) rule state
  eligibility:    {bits: 24, frac: 20, storage: int32}   # per-synapse rule state
  modulator:      {bits: 16, frac: 14, storage: int16}
  output:         {bits: 24, frac: 16, storage: int32}   # state of readouts
  parameter:      {bits: 16, storage: int16}             # tensor parameters: shared exponent
  constant:       {bits: 12}                             # mantissa bits of inlined constants (decays)
  schedule:       {bits: 16, storage: int16}             # tables of expressions in t: shared exponent
