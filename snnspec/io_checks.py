"""Shape checks of a model's inputs and state, shared by every backend's runtime.

Array-agnostic (only ``.shape`` is read: torch tensors and NumPy arrays alike), so a wrong input gets the
same readable message from the Torch and the fixed-point models instead of a matmul's or a broadcast's.
``known`` is a generated module's ``META["inputs"]`` (name -> ``{"size", "history"}``); inputs a network
does not read are ignored (an environment's whole observation dict may be passed)."""

from __future__ import annotations

from typing import Any, Iterable, Mapping

WINDOW = ("T", "B")
STEP = ("B",)


class ModelIO:
    """What a generated module's ``META`` says about the model's inputs and outputs (every backend's runtime
    inherits it)."""

    META: dict[str, Any]

    @property
    def input_sizes(self) -> dict[str, int]:
        return {k: v["size"] for k, v in self.META["inputs"].items()}

    @property
    def output_names(self) -> list[str]:
        return list(self.META["outputs"])


def input_tail(meta: Mapping[str, Any]) -> tuple[int, ...]:
    """The trailing shape of one input: ``(size,)``, or ``(history, size)`` for a windowed input."""
    return (meta["size"],) if meta.get("history", 1) == 1 else (meta["history"], meta["size"])


def check_inputs(known: Mapping[str, Mapping[str, Any]], inputs: Mapping[str, Any], lead: tuple[str, ...]) -> None:
    """Raise unless each input the network reads has the shape ``[*lead, *input_tail]`` (lead: WINDOW or STEP)."""
    if not inputs:
        raise ValueError(f"no inputs given; this network reads {list(known)}")
    for name, value in inputs.items():
        meta = known.get(name)
        if meta is None:
            continue
        tail = input_tail(meta)
        want = "[" + ", ".join([*lead, *map(str, tail)]) + "]"
        shape = getattr(value, "shape", None)
        if shape is None:
            raise TypeError(f"input '{name}' is a {type(value).__name__}; pass an array {want}")
        shape = tuple(shape)
        if len(shape) != len(lead) + len(tail) or shape[len(lead):] != tail:
            swapped = len(lead) + len(tail) + (1 if lead == STEP else -1)  # a window given to step(), or a step to run()
            hint = " (run() for a window, step() for one step)" if len(shape) == swapped else ""
            what = "a window's" if lead == WINDOW else "a step's"
            raise ValueError(f"input '{name}' has shape {shape}; {what} inputs are {want}{hint}")


def window_size(known: Mapping[str, Mapping[str, Any]], inputs: Mapping[str, Any]) -> tuple[int, int]:
    """(T, B) of a window after ``check_inputs(..., WINDOW)``: one T and one B across inputs, T > 0."""
    shapes = {k: tuple(v.shape[:2]) for k, v in inputs.items() if k in known}
    if not shapes:
        raise KeyError(f"none of the inputs {list(inputs)} is read by this network; it reads {list(known)}")
    T, B = next(iter(shapes.values()))
    if any(s != (T, B) for s in shapes.values()):
        raise ValueError(f"the inputs of a window are [T, B, ...] with one T and one B; got {shapes}")
    if T == 0:
        raise ValueError(f"an empty window: the inputs have T = 0 steps ({shapes})")
    return T, B


def step_size(known: Mapping[str, Mapping[str, Any]], inputs: Mapping[str, Any]) -> int:
    """B of a step after ``check_inputs(..., STEP)``: one B across inputs."""
    rows = {k: int(v.shape[0]) for k, v in inputs.items() if k in known}
    if not rows:
        raise KeyError(f"none of the inputs {list(inputs)} is read by this network; it reads {list(known)}")
    if len(set(rows.values())) > 1:
        raise ValueError(f"the inputs of a step are [B, ...] with one B; got {rows}")
    return next(iter(rows.values()))


def check_state(names: Iterable[str], state: Mapping[str, Any], batch: int) -> None:
    """Raise unless ``state`` has every state variable ``names`` of the network, each for ``batch`` rows."""
    missing = [n for n in names if n not in state]
    if missing:
        raise KeyError(f"the state lacks {missing[:6]}{' ...' if len(missing) > 6 else ''}: make it with "
                       f"init_state({batch}) of this network (a state is the dict that init_state/step/run return)")
    for k, v in state.items():
        shape = getattr(v, "shape", ())
        if len(shape) > 0 and shape[0] != batch:
            raise ValueError(f"the state holds {shape[0]} samples ('{k}') but the inputs {batch}; "
                             f"make it with init_state({batch})")


def check_done(done: Any, state: Mapping[str, Any]) -> None:
    """Raise unless ``done`` is a ``[B]`` mask of the state's B rows."""
    batch = {v.shape[0] for v in state.values() if len(getattr(v, "shape", ())) > 0}
    shape = tuple(done.shape)
    if len(shape) != 1 or batch != {shape[0]}:
        raise ValueError(f"reset_rows wants done as a bool [B] mask of the state's B = {sorted(batch)} rows; "
                         f"got shape {shape}")
