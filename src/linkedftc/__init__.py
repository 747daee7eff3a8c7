"""linkedftc: fault-tolerant control of two physically linked 2WD mobile robots.

The runtime loads the CasADi functions emitted into ``generated/`` by the SymPy
derivation (``derivation/``) and never imports SymPy itself.
"""

__version__ = "0.1.0"
