snnspec: 1
name: cycle_c
include: [cycle_b]
