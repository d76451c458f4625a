"""Compiled (numba) kernels over the ground network's CSR arrays."""
