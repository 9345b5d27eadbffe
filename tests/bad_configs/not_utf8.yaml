# expect: not UTF-8 text (byte 0xe9 at offset
physics: {model: point}
flip: {t_max: 3.0}  # café in Latin-1
