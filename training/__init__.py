"""Surrogate training (``suf train``) and checkpoints; arrives with the training issue."""
