snnspec: 1
name: cycle_b
include: [cycle_c]
