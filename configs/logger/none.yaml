# no logger
