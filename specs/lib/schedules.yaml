snnspec: 1
name: schedules
doc: Schedules over the step counter t (t = 1 on the first step after a reset).

schedules:
  stabilisation:
    expr: exp(1/t) - 1
    doc: >
      The paper's stabilisation term eta(t) = exp(1/t) - 1: large plastic updates right after a reset,
      decaying towards 0 so the adapted weights consolidate.
  constant_one:
    expr: 1.0
    doc: No schedule.
