snnspec: 1
neurons:
  12: {update: [v = 1]}
