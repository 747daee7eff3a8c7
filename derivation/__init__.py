"""SymPy derivation of the linked-2WD model and controller (Ma et al., AMCS 2017).

Data flows one way: ``derivation`` -> ``generated/`` -> ``linkedftc``.  Each step is a
plain function; :func:`derivation.emit.write_generated` writes the whole of
``generated/`` into a folder it is given.
"""
