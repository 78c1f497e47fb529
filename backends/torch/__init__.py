"""Torch backend: generated differentiable code (surrogate gradients, BPTT through spikes and plasticity)."""
