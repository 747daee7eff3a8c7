"""The paper check: each equation Ma et al. (AMCS 2017) print, transcribed and compared with the derivation."""
