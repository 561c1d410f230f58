paper --live 127.0.0.1:0
