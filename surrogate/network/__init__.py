"""The SUF surrogate network in its three forms, one module each (``docs/DESIGN.md`` §7).

- :mod:`~surrogate.network.arrays`: the architecture and weights as plain arrays, and the
  NumPy forward pass. No framework: importing it (or this package) imports no torch.
- :mod:`~surrogate.network.torch_module`: the PyTorch module that is trained.
- :mod:`~surrogate.network.casadi_export`: every symbolic (CasADi) form, nested and lifted.
"""

from surrogate.network.arrays import ACTIVATIONS, MLPArrays, MLPConfig, mlp_numpy

__all__ = ["ACTIVATIONS", "MLPArrays", "MLPConfig", "mlp_numpy"]
