"""SymPy derivation of the linked-2WD model and controller (Ma et al., AMCS 2017).

Data flows one way: ``linkedftc.derivation`` -> ``generated/`` -> ``linkedftc``.  Each step
is a plain function; :func:`linkedftc.derivation.emission.emit.write_generated` writes the whole of
``generated/`` into a folder it is given.  The repository keeps this package in the top-level
folder ``derivation/``; it is installed (and imported) as ``linkedftc.derivation`` only, so that
one module never lives under two names.
"""

if __name__ != "linkedftc.derivation":  # e.g. `import derivation` from the checkout's root
    raise ImportError(f"the derivation is the package linkedftc.derivation, not '{__name__}': "
                      "import linkedftc.derivation (pip install 'linkedftc[derive]')")
