snnspec: 1
name: include_network
include: [support/has_network]
