"""Base: errors aside, what every room needs and no room owns.

TOML record checking (``records``), shipped-file lookup (``resources``), Numba settings (``numba_config``)
atomic Zarr writes (``zarr_io``) and atomic text files (``atomic_text``). May use only ``dp_hev.errors`` and ``dp_hev._version``.
"""
