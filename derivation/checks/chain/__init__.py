"""Model-independent checks of any chain (``linkedftc verify --model``): emitted functions, energy, Kane."""
