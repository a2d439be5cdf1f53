"""Dataset generation from exact SUF solves (``suf datagen``); arrives with the dataset issue."""
