name: no_version
neurons: {}
