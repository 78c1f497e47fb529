snnspec: 1
name: include_cycle
include: [support/cycle_b]
