"""Model files: a TOML description of a state-space model (docs/models.md), read and
checked (``reader``: every error names the file, the line, the key and the reason, the
lines found by ``locations``), its expressions evaluated as written in Python floats and
in SymPy (``expressions``), its Jacobians and checks (``symbolic``), and the filters'
model at given constants (``build``)."""
