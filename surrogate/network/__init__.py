"""The SUF surrogate network in its three forms, one module each (``docs/DESIGN.md`` §7).

- :mod:`~surrogate.network.arrays`: the architecture and weights as plain arrays, and the
  NumPy forward pass. No framework: importing it (or this package) imports no torch.
- :mod:`~surrogate.network.torch_module`: the PyTorch module that is trained.
- :mod:`~surrogate.network.casadi_export`: every symbolic (CasADi) form, nested and lifted.
- :mod:`~surrogate.network.explicit` and :mod:`~surrogate.network.casadi_planning`: value, gradient
  and explicit Hessian in NumPy, and the planning cost's as one MX function with the weights as
  parameters (code-generated to C once per architecture).
"""

from surrogate.network.arrays import ACTIVATIONS, MLPArrays, MLPConfig, mlp_numpy

__all__ = ["ACTIVATIONS", "MLPArrays", "MLPConfig", "mlp_numpy"]
