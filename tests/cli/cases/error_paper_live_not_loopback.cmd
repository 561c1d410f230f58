paper --engine enki --live 0.0.0.0:8080
