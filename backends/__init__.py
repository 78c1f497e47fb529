"""Backends: one folder per target, each with templates of the same names (Brian2-style)."""
