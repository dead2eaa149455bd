%YAML:1.0--
   -mag[e{_"\xt: 40
i
   J