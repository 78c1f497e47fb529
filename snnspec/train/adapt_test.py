"""The adaptation test: a motor parameter steps in the middle of an episode; who recovers?

``robots`` robots on flat ground walk a fixed (0.5, 0, 0) command for ``seconds`` without auto-reset, all with
the nominal parameters (motor gain 1, Kp 20, Kd 0.5, friction 1), until at ``step_at`` seconds one parameter
steps (``QuadrupedEnv.set_parameters``, no reset): the motor gain 1.0 -> 0.8, or Kp 20 -> 12.5 (the issue's two),
or any ``PARAM=FROM:TO`` of motor_gain, kp, kd, friction (``kp=20:15``: a step a base policy survives), or
``redraw``: each robot's four parameters drawn from Table 1's ranges at the start and again at the step. Per control
step it records the mean over robots of the trunk-frame forward velocity and of the tracking reward
exp(-|v_xy - c_xy|^2 / 0.25) (legged_gym's, unscaled, in [0, 1]); for a plastic policy also the modulators
(the output of the module feeding them: mu, phi or the learned constants), the Frobenius norm of each robot's
plastic deviation dW and robot 0's spikes of the plastic layer's post population.

Windows of the summary: the 5 s before the step, the first 2 s after it, the last 5 s of the episode.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

SCENARIOS: dict[str, tuple[int, float, float, str]] = {
    "motor_gain": (0, 1.0, 0.8, "motor gain 1.0 -> 0.8"),
    "kp": (1, 20.0, 12.5, "Kp 20 -> 12.5"),
    # the training distribution's step: every robot starts with its own draw of all four parameters from
    # Table 1's ranges (RandomizationConfig) and gets a fresh draw at the step
    "redraw": (-1, float("nan"), float("nan"), "all four parameters redrawn from Table 1's ranges"),
}
PARAMETERS = ("motor_gain", "kp", "kd", "friction")  # the order of QuadrupedEnv.set_parameters' columns
_LABELS = ("motor gain", "Kp", "Kd", "friction")
TRACKING_SIGMA = 0.25
#: the labels of a run directory's phases, in the order they are compared
RUN_PHASES = {"pretrain": "non-adaptive SNN", "plastic": "plastic SNN (no mu)", "expert": "expert (reads e)",
              "sma": "SMA (mu)", "estimator": "SMA (phi)"}


class ScenarioError(ValueError):
    """A scenario that is neither a named one nor PARAM=FROM:TO."""


def parse_scenario(text: str) -> tuple[int, float, float, str]:
    """(parameter index, value before, value after, label) of a named scenario or of ``PARAM=FROM:TO``."""
    if text in SCENARIOS:
        return SCENARIOS[text]
    name, sep, values = text.partition("=")
    lo, sep2, hi = values.partition(":")
    if not sep or not sep2 or name not in PARAMETERS:
        raise ScenarioError(f"{text}: expected one of {', '.join(SCENARIOS)}, or PARAM=FROM:TO with PARAM one of "
                            f"{', '.join(PARAMETERS)} (e.g. kp=20:15)")
    try:
        before, after = float(lo), float(hi)
    except ValueError:
        raise ScenarioError(f"{text}: FROM and TO must be numbers (e.g. kp=20:15)") from None
    if not (before > 0 and after > 0 and np.isfinite(before) and np.isfinite(after)):
        raise ScenarioError(f"{text}: FROM and TO must be positive")
    index = PARAMETERS.index(name)
    return index, before, after, f"{_LABELS[index]} {before:g} -> {after:g}"


def slug(text: str) -> str:
    """A file-name part for a scenario (``kp=20:15`` -> ``kp_20_15``)."""
    return "".join(c if c.isalnum() or c == "." else "_" for c in text)


@dataclass
class Trace:
    """One contender in one scenario: per control step (means over robots) and the plastic layer's record."""

    name: str
    scenario: str
    dt: float
    step_at: float
    vx: np.ndarray
    tracking: np.ndarray
    falls: int
    modulators: np.ndarray | None = None  # [S, M] mean over robots
    dw_norm: np.ndarray | None = None  # [S] mean over robots
    raster: np.ndarray | None = None  # [S, N] robot 0's post spikes (the control step's last network step)
    layer: str = ""
    split: list[tuple[str, int, int]] = field(default_factory=list)  # (modulator name, start, end) of the routes
    vx_robots: np.ndarray | None = None  # [S, R] every robot's forward velocity
    tracking_robots: np.ndarray | None = None  # [S, R] every robot's tracking reward

    def window(self, a: float, b: float) -> slice:
        return slice(int(round(a / self.dt)), int(round(b / self.dt)))

    def windows(self, seconds: float) -> dict[str, slice]:
        """The summary's windows: 5 s before the step, the first 2 s after it, the episode's last 5 s."""
        return {"before": self.window(self.step_at - 5, self.step_at), "after_2s": self.window(self.step_at, self.step_at + 2),
                "last_5s": self.window(seconds - 5, seconds)}

    def summary(self, seconds: float) -> dict[str, Any]:
        w = self.windows(seconds)
        out: dict[str, Any] = {"falls": self.falls}
        for k, s in w.items():
            out[f"vx_{k}"] = round(float(self.vx[s].mean()), 4)
            if self.vx_robots is not None and self.vx_robots.shape[1] > 1:  # over robots: each robot's window mean
                out[f"vx_{k}_se"] = round(_standard_error(self.vx_robots[s].mean(0)), 4)
            out[f"tracking_{k}"] = round(float(self.tracking[s].mean()), 4)
            if self.tracking_robots is not None and self.tracking_robots.shape[1] > 1:
                out[f"tracking_{k}_se"] = round(_standard_error(self.tracking_robots[s].mean(0)), 4)
        out["recovered"] = round(out["vx_last_5s"] - out["vx_after_2s"], 4)
        out["retained"] = round(out["vx_last_5s"] / out["vx_before"], 4) if out["vx_before"] else None
        if self.dw_norm is not None:  # why a plastic policy does or does not adapt
            k = int(round(self.step_at / self.dt))
            second = int(round(1 / self.dt))
            out["dW_norm_before"] = float(self.dw_norm[w["before"]].mean())
            out["dW_norm_last_5s"] = float(self.dw_norm[w["last_5s"]].mean())
            out["dW_rate_1s_before"] = float(self.dw_norm[k - 1] - self.dw_norm[k - 1 - second])
            out["dW_rate_1s_after"] = float(self.dw_norm[min(k + second, len(self.dw_norm) - 1)] - self.dw_norm[k - 1])
        if self.modulators is not None:
            before, after = self.modulators[w["before"]].mean(0), self.modulators[w["last_5s"]].mean(0)
            out["modulator_mean_abs"] = float(np.abs(before).mean())
            out["modulator_shift"] = float(np.abs(after - before).mean())  # did the modulators see the change?
        return out


def _standard_error(x: np.ndarray) -> float:
    return float(x.std(ddof=1) / np.sqrt(len(x)))


def paired_effect(a: Trace, b: Trace, seconds: float, field: str = "vx") -> dict[str, float]:
    """Mean and standard error over robots of ``a``'s forward velocity (``field`` "vx") or tracking reward
    ("tracking", what training maximises) minus ``b``'s, per summary window, for two traces of the same robots
    (same seed and scenario): e.g. a plastic policy against itself with dW held at 0. Pairing removes the
    robots' own scatter for as long as the two runs stay alike; once the gaits differ the robots decorrelate
    from their twins and the error grows towards that of two unpaired means."""
    xa, xb = getattr(a, f"{field}_robots"), getattr(b, f"{field}_robots")
    if xa is None or xb is None or xa.shape != xb.shape:
        raise ValueError("paired_effect needs two traces of the same robots")
    out = {}
    for k, s in a.windows(seconds).items():
        d = xa[s].mean(0) - xb[s].mean(0)
        out[k] = round(float(d.mean()), 4)
        out[f"{k}_se"] = round(_standard_error(d), 4) if len(d) > 1 else float("nan")
    return out


def plastic_layer(policy: Any) -> tuple[str, str, str, list[tuple[str, int, int]]] | None:
    """(projection, post population, feeding module, routes) of the policy's first plastic projection that
    takes modulators, or None."""
    ir = policy.net.ir
    for e in ir.projections():
        if not e.plastic:
            continue
        routes, feeder = [], ""
        for m in ir.nodes("modulator"):
            if not m.name.startswith(f"{e.name}."):
                continue
            for src, _, d in ir.graph.in_edges(m.name, data=True):
                if d["ir"].kind == "route":
                    feeder = src
                    routes.append((m.name.split(".", 1)[1], d["ir"].lo, d["ir"].hi))
        if feeder:
            return e.name, e.target, feeder, routes
    return None


def redrawn_parameters(robots: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``redraw`` scenario's parameters [robots, 4] before and after the step: independent uniform draws
    from Table 1's ranges (``RandomizationConfig``'s), from a generator of ``seed`` (the same for every
    contender, so that their runs pair robot by robot)."""
    from snnspec.sim.config import RandomizationConfig

    ranges = RandomizationConfig()
    rng = np.random.default_rng([seed, 1])
    low = np.array([getattr(ranges, p).low for p in PARAMETERS])
    high = np.array([getattr(ranges, p).high for p in PARAMETERS])
    return rng.uniform(low, high, (robots, 4)), rng.uniform(low, high, (robots, 4))


def scenario_env(scenario: str, robots: int, seconds: float, seed: int,
                 command: tuple[float, float, float] = (0.5, 0.0, 0.0), history_len: int = 0,
                 privileged: str = "raw") -> tuple[Any, np.ndarray, np.ndarray]:
    """The test's environment (flat ground, ``command``, no auto-reset, episodes a second longer than
    ``seconds``, e defined as ``privileged`` says) and the scenario's per-robot parameters before and after the
    step, [robots, 4] each."""
    from snnspec.sim.config import EnvConfig
    from snnspec.sim.env import QuadrupedEnv
    from snnspec.train.walk_test import eval_config

    index, before, after, _ = parse_scenario(scenario)
    cfg = eval_config(EnvConfig(), command).to_dict()
    cfg["episode_length_s"] = seconds + 1.0
    cfg["privileged"] = privileged
    if history_len:
        cfg["history_len"] = history_len
    env = QuadrupedEnv(robots, EnvConfig.from_dict(cfg), seed=seed, auto_reset=False)
    if index < 0:
        nominal, changed = redrawn_parameters(robots, seed)
    else:
        from snnspec.sim.randomization import NOMINAL

        nominal = np.tile(np.array(NOMINAL), (robots, 1))
        nominal[:, index] = before
        changed = nominal.copy()
        changed[:, index] = after
    return env, nominal, changed


@torch.no_grad()
def run(policy: Any, name: str, scenario: str, *, robots: int = 64, seconds: float = 20.0, step_at: float = 10.0,
        seed: int = 12345, command: tuple[float, float, float] = (0.5, 0.0, 0.0), raster_s: float = 1.0,
        frozen: bool = False, blind: bool = False, privileged: str = "raw") -> Trace:
    """One contender in one scenario. ``frozen`` holds the plastic deviation dW at 0 after every control step
    (the rule's traces still run): the same policy with its plasticity switched off, for an ablation.
    ``blind`` feeds the policy the privileged vector e of before the step for the rest of the episode (the
    robots' parameters do step): the same policy not told of the change, so that its run against the plain one
    says what knowing e is worth (for SMA: the modulators do not move at the step); for a policy that reads the
    (observation, action) history through an estimator, the window phi sees is held as well, so phi's estimate
    stays its pre-step one while the policy's own observation goes on. ``privileged``: how the
    policy's training defined e (``EnvConfig.privileged``, ``policy.privileged_mode``)."""
    from snnspec.train.walk_test import trunk_velocity

    frames = policy.net.META["inputs"].get("history", {}).get("history")
    env, nominal, changed = scenario_env(scenario, robots, seconds, seed, command, int(frames) if frames else 0,
                                         privileged)
    layer = plastic_layer(policy)
    ids = np.arange(robots)
    try:
        obs, priv = env.reset()
        env.set_parameters(ids, nominal)
        priv = env.privileged
        state = policy.init_state(robots)
        steps = int(round(seconds / env.dt))
        k_step = int(round(step_at / env.dt))
        raster_from, raster_to = k_step - int(raster_s / env.dt), k_step + int(raster_s / env.dt)
        mods, dws, raster, per_robot, track_robot = [], [], [], [], []
        dev = policy.device
        hist = policy.reads_history
        for k in range(steps):
            if k == k_step:
                told, told_h = priv, (env.history.to(dev) if hist else None)
                env.set_parameters(ids, changed)
                priv = env.privileged
            if blind and k >= k_step:
                priv = told
            h = env.history.to(dev) if hist else None
            if blind and hist and k >= k_step:
                h = told_h  # phi's window as it was before the step: its estimate does not move
            probes = (layer[1],) if layer else ()
            action, state, seen = policy.probe(obs.to(dev), priv.to(dev), state, probes, h)
            if frozen and layer is not None:
                state = {**state, f"{layer[0]}__dW": torch.zeros_like(state[f"{layer[0]}__dW"])}
            if layer is not None:
                mods.append(policy.module(layer[2], policy._inputs(obs, priv, h)).mean(0).cpu().numpy())
                dw = state.get(f"{layer[0]}__dW")
                dws.append(float(dw.flatten(1).norm(dim=1).mean()) if dw is not None else 0.0)
                if raster_from <= k < raster_to:
                    raster.append(seen[layer[1]][0].cpu().numpy())
            obs, priv, *_ = env.step(action.to("cpu"))
            v = trunk_velocity(env.sim)
            per_robot.append(np.asarray(v[:, 0], dtype=np.float64))
            err = (v[:, 0] - command[0]) ** 2 + (v[:, 1] - command[1]) ** 2
            track_robot.append(np.exp(-np.asarray(err, dtype=np.float64) / TRACKING_SIGMA))
        falls = int(env.terminated_once.sum())
    finally:
        env.close()
    vx_robots, tracking_robots = np.array(per_robot), np.array(track_robot)  # [S, R]
    return Trace(name, scenario, env.dt, step_at, vx_robots.mean(1), tracking_robots.mean(1), falls,
                 np.array(mods) if mods else None, np.array(dws) if dws else None,
                 np.array(raster) if raster else None, layer[1] if layer else "", layer[3] if layer else [],
                 vx_robots, tracking_robots)


def figures(traces: list[Trace], out: Path, seconds: float) -> list[Path]:
    """PNG figures: velocity over time per scenario (every contender), and per plastic contender its
    modulators, dW norm and spike raster around the step."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name in dict.fromkeys(t.scenario for t in traces):
        ts = [t for t in traces if t.scenario == name]
        label = parse_scenario(name)[3]
        fig, ax = plt.subplots(figsize=(9, 4))
        for t in ts:
            w = min(25, len(t.vx))  # a 0.5-s moving average, centred, over full windows only
            smooth = np.convolve(t.vx, np.ones(w) / w, mode="valid")
            ax.plot((np.arange(len(smooth)) + (w - 1) / 2) * t.dt, smooth, label=t.name)
        ax.axvline(ts[0].step_at, color="k", ls="--", lw=1)
        ax.axhline(0.5, color="grey", ls=":", lw=1)
        ax.set(xlabel="time (s)", ylabel="forward velocity (m/s, 0.5-s mean)", xlim=(0, seconds),
               title=f"{label} at t = {ts[0].step_at:g} s")
        ax.legend(fontsize=8)
        fig.tight_layout()
        path = out / f"velocity_{slug(name)}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
        for t in ts:
            if t.modulators is None:
                continue
            fig, axes = plt.subplots(3, 1, figsize=(9, 8), gridspec_kw={"height_ratios": [2, 1, 2]})
            time_s = np.arange(len(t.vx)) * t.dt
            for (mname, a, b), color in zip(t.split or [("m", 0, t.modulators.shape[1])], ("C0", "C3", "C2")):
                m = t.modulators[:, a:b]
                axes[0].plot(time_s, m.mean(1), color=color, label=f"{mname} (mean over {b - a})")
                axes[0].fill_between(time_s, m.min(1), m.max(1), color=color, alpha=0.15)
            axes[0].set(ylabel="modulator", title=f"{t.name}: {label}")
            axes[0].legend(fontsize=8)
            axes[1].plot(time_s, t.dw_norm, color="k")
            axes[1].set(ylabel="||dW|| (mean over robots)")
            for a in axes[:2]:
                a.axvline(t.step_at, color="k", ls="--", lw=1)
            if t.raster is not None:
                r = t.raster
                k0 = t.step_at - len(r) / 2 * t.dt
                tt, nn = np.nonzero(r > 0.5)
                axes[2].scatter(k0 + tt * t.dt, nn, s=2, c="k", marker="|")
                axes[2].axvline(t.step_at, color="r", ls="--", lw=1)
                axes[2].set(xlabel="time (s)", ylabel=f"{t.layer} neuron (robot 0)")
            fig.tight_layout()
            who = "".join(c if c.isalnum() else "_" for c in t.name).strip("_").lower()
            path = out / f"plastic_{who}_{slug(name)}.png"
            fig.savefig(path, dpi=110)
            plt.close(fig)
            written.append(path)
    return written


def contenders(run_dir: Path | None, named: list[tuple[str, Path]]) -> list[tuple[str, Path]]:
    """The (label, policy folder) pairs: the phases of a run directory present in it, then the named ones."""
    found = []
    if run_dir is not None:
        for phase, label in RUN_PHASES.items():
            if (run_dir / phase / "policy" / "weights.pt").is_file():
                found.append((label, run_dir / phase / "policy"))
    return found + named
