"""Checks of the derivation: against the paper's printed equations (paper/) and, for any chain, against
independent routes (chain/)."""
