"""pgf_mjx: MuJoCo/MJX multi-robot search-and-capture (PGF-MAPPO) simulator and training stack."""

__version__ = "0.1.0"
