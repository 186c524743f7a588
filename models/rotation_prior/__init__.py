"""The rotation prior R0 (paper Sec. III-D): the 24 axis-aligned candidate palm rotations and an
implicit-PDF style scorer (:mod:`.model`), and its trainer (:mod:`.train`)."""
