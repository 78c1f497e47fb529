snnspec: 1
name: café
