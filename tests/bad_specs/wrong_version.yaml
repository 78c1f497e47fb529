snnspec: 2
name: future
