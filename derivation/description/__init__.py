"""What a model is: its description (TOML files, the built-in catalogue), its chain geometry and its
parameters."""
