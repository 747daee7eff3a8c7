"""What generated/ holds and how it is written: CasADi functions, C code, the manifest, the output folder."""
