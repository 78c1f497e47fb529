snnspec: 1
name: a
---
snnspec: 1
name: b
