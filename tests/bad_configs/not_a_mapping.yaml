# expect: config: must be a mapping of sections
- physics
- flip
