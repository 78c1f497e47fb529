snnspec: 1
name: constant_reserved_name
constants:
  t: 5.0
