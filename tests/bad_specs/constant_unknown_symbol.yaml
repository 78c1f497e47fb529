snnspec: 1
name: constant_unknown_symbol
constants:
  tau_m: 10.0
  alpha_m: exp(-dt / tau_n)
