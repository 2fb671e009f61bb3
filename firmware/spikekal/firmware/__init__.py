"""Target-side sources (start-up code, linker script, C header), read with importlib.resources."""
