# expect: not valid YAML
physics: {model: point
flip: [

