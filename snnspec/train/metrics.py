"""Per-iteration metrics of a phase: one CSV row and one TensorBoard scalar each per iteration.

The CSV's columns are fixed when the phase starts (an empty cell where an iteration has no value, e.g. the
walk test between evaluations). On resume, rows after the checkpoint's iteration (the iteration that was in
flight when the run stopped) are dropped, so the file reads as if the run had never stopped.
"""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path
from typing import Any


class MetricsLog:
    def __init__(self, folder: Path, columns: list[str], resume_after: int | None = None,
                 tensorboard: bool = True) -> None:
        self.path = folder / "metrics.csv"
        self.columns = ["iteration", *[c for c in columns if c != "iteration"]]
        rows: list[dict[str, str]] = []
        if resume_after is not None and self.path.exists():
            with open(self.path, newline="") as f:
                rows = [r for r in csv.DictReader(f) if int(r["iteration"]) <= resume_after]
        tmp = self.path.with_suffix(".csv.tmp")
        with open(tmp, "w", newline="") as f:
            w = csv.DictWriter(f, self.columns, extrasaction="ignore")
            w.writeheader()
            w.writerows(rows)
        os.replace(tmp, self.path)
        self._file = open(self.path, "a", newline="")
        self._csv = csv.DictWriter(self._file, self.columns, extrasaction="ignore")
        self._tb = None
        if tensorboard:
            from torch.utils.tensorboard import SummaryWriter

            self._tb = SummaryWriter(str(folder / "tensorboard"))

    def write(self, iteration: int, values: dict[str, Any]) -> None:
        row = {"iteration": iteration}
        for k in self.columns[1:]:
            v = values.get(k)
            row[k] = "" if v is None or (isinstance(v, float) and math.isnan(v)) else (f"{v:.6g}" if isinstance(v, float) else v)
        self._csv.writerow(row)
        self._file.flush()
        if self._tb is not None:
            for k, v in values.items():
                if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
                    self._tb.add_scalar(k, v, iteration)
            self._tb.flush()

    def close(self) -> None:
        self._file.close()
        if self._tb is not None:
            self._tb.close()
