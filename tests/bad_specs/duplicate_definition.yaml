snnspec: 1
name: dup
include: [lib/neurons]
neurons:
  lif:
    state: {v: 0.0}
    update: [v = I]
