# no learning-rate schedule (the key is null)
