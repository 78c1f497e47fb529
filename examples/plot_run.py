"""Plot what ``snnspec run`` recorded: a spike raster per spiking population, the recorded states and the
outputs of sample 0 over time.

    snnspec run examples/coba_stdp.yaml -n 2000 -o runs/coba -s exc.v
    python examples/plot_run.py runs/coba/run.npz -o runs/coba/run.png
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("record", type=Path, help="run.npz written by snnspec run")
    ap.add_argument("-o", "--out", type=Path, help="PNG to write (default: beside the record)")
    ap.add_argument("--sample", type=int, default=0, help="which batch row to plot")
    args = ap.parse_args()
    rec = np.load(args.record)
    t = rec["t_ms"]
    keys = [k for k in rec.files if k != "t_ms"]
    fig, axes = plt.subplots(len(keys), 1, figsize=(9, 2.2 * len(keys)), sharex=True, squeeze=False)
    for ax, key in zip(axes[:, 0], keys):
        data = rec[key][:, args.sample, :]
        if key.startswith("spikes."):
            steps, neurons = np.nonzero(data)
            ax.scatter(t[steps], neurons, s=2, marker="|", color="k")
            rate = data.mean() * 1000.0 / float(t[0])
            ax.set_ylabel("neuron")
            ax.set_title(f"{key[7:]}: spikes ({rate:.1f} Hz mean)", fontsize=9)
        else:
            ax.plot(t, data[:, : min(data.shape[1], 5)], lw=0.8)
            ax.set_title(key, fontsize=9)
    axes[-1, 0].set_xlabel("time (ms)")
    fig.tight_layout()
    out = args.out or args.record.with_suffix(".png")
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
