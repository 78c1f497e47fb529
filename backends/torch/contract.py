"""The Torch backend behind the backend contract (``snnspec/backend.py``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any


class TorchBackend:
    name = "torch"
    summary = "differentiable PyTorch code: surrogate gradients, BPTT through spikes and plastic weights"
    package = Path(__file__).parent

    def split_options(self, ir: Any, options: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
        """Generation: ``surrogate`` ("smooth": exact gradients, for checks) and ``batched``; model: ``dtype``,
        ``checkpoint_steps``, ``compile`` (and ``surrogate`` again, which the model applies)."""
        options = dict(options)
        surrogate = options.pop("surrogate", None)
        gen = {"exact": surrogate == "smooth", "batched": bool(options.pop("batched", True))}
        model = {"surrogate": surrogate}
        for key in ("dtype", "checkpoint_steps", "compile"):
            if key in options:
                model[key] = options.pop(key)
        if options:
            raise TypeError(f"unknown options {sorted(options)}")
        return gen, model

    def generate(self, ir: Any, digest: str = "", **options: Any) -> str:
        from snnspec.backends.torch.lower import generate

        return generate(ir, digest=digest, **options)

    def build(self, module: Any, ir: Any, device: Any, seed: int, **options: Any) -> Any:
        import torch

        ckpt = options.pop("checkpoint_steps", None)
        model = module.Network(device=device, dtype=options.pop("dtype", torch.float32), seed=seed,
                               surrogate=options.pop("surrogate", None), compile=bool(options.pop("compile", False)))
        if ckpt is not None:
            model.checkpoint_steps = int(ckpt)
        return model

    def compile_outputs(self, ir: Any, folder: Path) -> list[Path]:
        return []


BACKEND = TorchBackend()
