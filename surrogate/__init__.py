"""Neural SUF surrogate: feature maps, networks and their CasADi export (DESIGN §4, `suf-surrogate`).

Does not import ``trajopt``. Its contents arrive with the surrogate-training issue.
"""
