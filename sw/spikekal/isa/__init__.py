"""The instruction set: the single-source table and what is derived from it."""
