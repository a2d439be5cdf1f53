"""Robot models, the exact SUF of a state (DESIGN §3) and, later, trajectory optimisation (DESIGN §4).

Data flows one way: ``trajopt`` core <- ``datagen`` <- ``training``.
"""

__version__ = "0.1.0"
