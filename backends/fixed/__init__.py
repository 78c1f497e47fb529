"""Fixed-point NumPy backend: integer arithmetic with the bit widths declared in the spec."""
