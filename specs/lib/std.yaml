snnspec: 1
name: std
doc: The whole standard library in one include.
include: [neurons, schedules, traces, stdp, eligibility, three_factor]
