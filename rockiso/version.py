"""rockiso's version, in a module of its own so that what records it (provenance, the command line)
imports a leaf, not the package's face (which loads rockiso.run on first use)."""

__version__ = "0.1.0"
