"""Baselines and the comparison harness (PETS and ablations, PE+LSTM, CaDM, Dubins, SB3,
``sa-compare``): tracked in the baselines issue; this package holds them as they land."""
