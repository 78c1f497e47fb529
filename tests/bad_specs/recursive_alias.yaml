snnspec: 1
name: rec
neurons: &n
  x: *n
