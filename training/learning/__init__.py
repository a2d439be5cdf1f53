"""Training the surrogate: the dataset reader, the fit, the training run and the `suf learn` loop."""
