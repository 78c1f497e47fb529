snnspec: 1
neurons:
	lif: {}
