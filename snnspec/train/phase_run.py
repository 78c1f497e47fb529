"""What every training phase shares: the policy and its optimiser, the robots, checkpoints, the loop.

A phase subclass says what one iteration does (``iterate``: collect a window and update, returning the metrics
row) and which columns it logs; ``run`` does the rest: resume from ``checkpoint.pt``, iterate until the phase's
``iterations``, its time budget or (``walk_test.stop_when_walks``) its first walk, run the walk test every
``walk_test.every`` iterations, write the CSV/TensorBoard row and the resume state after every iteration (kept
checkpoints every ``checkpoint_every``), and at the end the phase's policy folder and ``done.json``.

The resume state is everything that changes: the policy (weights, log std), the optimiser, the torch generator
(action noise, minibatch order), the environment (``QuadrupedEnv.snapshot``), each robot's network state and
the current observations, and the phase's own counters; a resumed run continues bit for bit on the CPU.
"""

from __future__ import annotations

import json
import time
from collections import deque
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch

from snnspec.train import checkpoint as ckpt
from snnspec.train.experiment import PhasePlan


class PhaseRun:
    algorithm = ""

    def __init__(self, plan: PhasePlan, folder: Path, *, seed: int, device: str = "cpu",
                 start_from: Path | None = None,
                 progress: Callable[[str, int, int, dict[str, Any]], None] | None = None,
                 echo: Callable[[str], None] = print) -> None:
        import snnspec
        from snnspec import policy as policy_io
        from snnspec.sim.env import QuadrupedEnv
        from snnspec.train.actor_critic import ActorCritic, Drive

        self.plan, self.cfg, self.folder = plan, plan.settings, folder
        self.device = torch.device(device)
        self.progress, self.echo = progress, echo
        self.seed = seed
        net = snnspec.load(plan.policy, backend="torch", device=self.device, seed=seed)
        #: the policy spec as this run read it (saved with the policy: an edit during the run does not reach it)
        self.spec_text = Path(plan.policy).read_text(encoding="utf-8")
        self.policy = ActorCritic(net, QuadrupedEnv.action_dim, self.cfg.init_std, Drive.of(self.cfg.actor))
        #: the network tensors taken from the previous phase's policy
        self.transferred: list[str] = []
        if start_from is not None:
            from snnspec.train.runner import TrainError

            why = policy_io.privileged_mismatch(start_from, plan.env.privileged)
            if why:
                raise TrainError(f"phase '{plan.name}' starts from a policy it cannot run: {why}")
            taken = self.transferred = policy_io.transfer(self.policy, start_from)
            echo(f"phase '{plan.name}': {len(taken)} tensors from {start_from}")
        self.optimizer = torch.optim.Adam(self.param_groups())
        self.generator = torch.Generator().manual_seed(seed)
        self.env = QuadrupedEnv(self.cfg.num_envs, plan.env, seed=seed)
        self.obs, self.priv = self.env.reset()
        # desynchronise the episodes (rsl_rl's init_at_random_ep_len): time-outs spread over the run
        rng = np.random.default_rng(seed)
        self.env.sim.episode_step[:] = rng.integers(0, self.env.max_episode_steps, size=self.cfg.num_envs)
        self.state = self.policy.init_state(self.cfg.num_envs)
        self.iteration = 0
        self.elapsed_s = 0.0
        self.first_walk: dict[str, Any] | None = None
        self.last_walk: dict[str, Any] | None = None
        self.terms = list(self.env.sim.reward_terms)
        #: the last 100 finished episodes' (return, length): the logged means (rsl_rl's reward buffer)
        self.episodes: deque[tuple[float, float]] = deque(maxlen=100)
        self.finished = 0  # episodes finished in the current iteration

    # ------------------------------------------------------------------ what a phase defines
    def param_groups(self) -> list[dict[str, Any]]:
        """The optimiser's parameter groups: the actor's (at ``actor_lr`` if set) and the critic's (``lr``)."""
        actor, critic = self.policy.parameter_groups()
        return [{"params": actor, "lr": self.cfg.actor_lr or self.cfg.lr, "name": "actor"},
                {"params": critic, "lr": self.cfg.lr, "name": "critic"}]

    def taken_and_new_groups(self) -> list[dict[str, Any]]:
        """Three groups: the network's weights (``actor_lr``, default ``lr``: pre-trained in the phases before);
        what the phase adds -- the modules that feed the modulators (mu), the rules' learnable parameters, and
        any network tensor not taken from ``--start-from`` (e.g. a new projection) -- with the log std
        (``lr``); the critic (``lr``)."""
        actor, critic = self.policy.parameter_groups()
        ir = self.policy.net.ir
        feeders = {src for m in ir.nodes("modulator") for src in ir.graph.predecessors(m.name)}
        rule_params = {f"net.params.{e.name}__{k}" for e in ir.projections() if e.plastic for k in e.rule_params}
        names = {id(p): n for n, p in self.policy.named_parameters()}
        taken = {f"net.{k}" for k in self.transferred}

        def new(n: str) -> bool:
            return (n == "log_std" or n in rule_params or any(n.startswith(f"net.mods.{f}.") for f in feeders)
                    or bool(taken) and n not in taken)

        lr = self.cfg.lr
        return [{"params": [p for p in actor if not new(names[id(p)])], "lr": self.cfg.actor_lr or lr, "name": "actor"},
                {"params": [p for p in actor if new(names[id(p)])], "lr": lr, "name": "plastic"},
                {"params": critic, "lr": lr, "name": "critic"}]

    def dw_norm(self, state: dict[str, Any]) -> float:
        """||dW|| per robot, mean over robots, summed over the plastic projections (0 without plasticity)."""
        dw = [state[k] for k in self.policy.net.META["synapse_state"] if k.endswith("__dW")]
        return float(torch.stack([d.flatten(1).norm(dim=1).mean() for d in dw]).sum()) if dw else 0.0

    def collect(self) -> tuple[Any, dict[str, Any]]:
        """Run the robots for one window; returns (the window, its metrics)."""
        raise NotImplementedError

    def update(self, data: Any) -> dict[str, Any]:
        """Learn from a window; returns the update's metrics."""
        raise NotImplementedError

    def iterate(self) -> dict[str, Any]:
        """One iteration, ``collect`` then ``update``, timed; returns its metrics row (without the walk test
        and wall time)."""
        a = time.perf_counter()
        data, stats = self.collect()
        b = time.perf_counter()
        upd = self.update(data)
        c = time.perf_counter()
        n = self.cfg.num_envs * self.cfg.steps_per_env
        return {**stats, **upd, "time/collect_s": b - a, "time/update_s": c - b,
                "env_steps_per_s": n / max(b - a, 1e-9), "samples_per_s": n / max(c - a, 1e-9)}

    def columns(self) -> list[str]:
        raise NotImplementedError

    def common_columns(self) -> list[str]:
        return (["samples", "return_mean", "episode_length", "episodes", "reward_per_step"]
                + [f"reward/{k}" for k in self.terms])

    def tail_columns(self) -> list[str]:
        return ([f"rate/{p}" for p in self.policy.spiking]
                + ["walk/vx", "walk/vy", "walk/falls", "walk/walks",
                   "time/collect_s", "time/update_s", "time/env_s", "env_steps_per_s", "wall_s"])

    # ------------------------------------------------------------------ checkpoints
    def snapshot(self) -> dict[str, Any]:
        return {
            "phase": self.plan.name, "policy_spec": str(self.plan.policy), "spec_text": self.spec_text,
            "iteration": self.iteration, "elapsed_s": self.elapsed_s,
            "policy": self.policy.state_dict(), "optimizer": self.optimizer.state_dict(),
            "generator": self.generator.get_state(), "env": self.env.snapshot(),
            "actor_state": {k: v.detach().cpu() for k, v in self.state.items()},
            "obs": self.obs.cpu(), "priv": self.priv.cpu(), "first_walk": self.first_walk, "last_walk": self.last_walk,
            "episodes": list(self.episodes),
        }

    def restore(self, snap: dict[str, Any]) -> None:
        if snap.get("phase") != self.plan.name:
            raise ckpt.CheckpointError(f"the checkpoint belongs to phase '{snap.get('phase')}', not '{self.plan.name}'")
        try:
            self.policy.load_state_dict(snap["policy"])
        except RuntimeError as exc:
            raise ckpt.CheckpointError(f"the checkpoint's weights do not fit {self.plan.policy}: {exc}") from None
        self.optimizer.load_state_dict(snap["optimizer"])
        self.generator.set_state(snap["generator"])
        self.env.restore(snap["env"])
        self.state = {k: v.to(self.device) for k, v in snap["actor_state"].items()}
        self.obs, self.priv = snap["obs"], snap["priv"]
        self.iteration = int(snap["iteration"])
        self.elapsed_s = float(snap["elapsed_s"])
        self.first_walk, self.last_walk = snap.get("first_walk"), snap.get("last_walk")
        self.episodes.clear()
        self.episodes.extend(tuple(e) for e in snap.get("episodes", []))

    # ------------------------------------------------------------------ helpers for iterate()
    def episode_stats(self) -> dict[str, Any]:
        """Means over the last 100 finished episodes, and how many finished in this iteration."""
        return {"return_mean": float(np.mean([e[0] for e in self.episodes])) if self.episodes else None,
                "episode_length": float(np.mean([e[1] for e in self.episodes])) if self.episodes else None,
                "episodes": self.finished}

    def step_env(self, action: torch.Tensor, terms: dict[str, float], T: int) -> tuple[Any, ...]:
        """Step the robots; accumulate the reward terms (per-step means / T) and finished episodes."""
        obs, priv, reward, terminated, truncated, info = self.env.step(action.to("cpu"))
        for k, v in info["reward_terms"].items():
            terms[k] = terms.get(k, 0.0) + float(v.mean()) / T
        done = terminated | truncated
        if bool(done.any()):
            ids = info["done_ids"]
            self.finished += len(ids)
            self.episodes.extend(zip(info["episode_return"][ids].tolist(), info["episode_length"][ids].tolist()))
        return obs, priv, reward, done, truncated

    def record_step(self, data: Any, t: int, reward: torch.Tensor, done: torch.Tensor, truncated: torch.Tensor,
                    state: dict[str, torch.Tensor], rates_now: dict[str, float], rates: dict[str, float]
                    ) -> dict[str, torch.Tensor]:
        """Store step ``t``'s reward and flags in the window, add its firing rates (/T) to ``rates``, and return
        the network state with the finished robots' rows fresh."""
        dev = self.device
        data.rewards[t] = reward.to(dev)
        data.dones[t] = done.to(dev)
        data.timeouts[t] = truncated.to(dev)
        for k, v in rates_now.items():
            rates[k] = rates.get(k, 0.0) + v / data.T
        return self.policy.reset_rows(state, done.to(dev)) if bool(done.any()) else state

    # ------------------------------------------------------------------ the loop
    def run(self) -> dict[str, Any]:
        from snnspec import policy as policy_io
        from snnspec.train.metrics import MetricsLog
        from snnspec.train.ppo import NonFiniteError
        from snnspec.train.runner import TrainError
        from snnspec.train.walk_test import walk_test

        cfg, folder = self.cfg, self.folder
        resume_path = folder / "checkpoint.pt"
        resumed = resume_path.is_file()
        if resumed:
            try:
                self.restore(ckpt.load(resume_path))
            except ckpt.CheckpointError as exc:
                raise TrainError(f"phase '{self.plan.name}': {exc}") from None
            self.echo(f"phase '{self.plan.name}': resumed at iteration {self.iteration} from {resume_path}")
        folder.mkdir(parents=True, exist_ok=True)
        log = MetricsLog(folder, self.columns(), resume_after=self.iteration if resumed else None)
        samples_per_it = cfg.num_envs * cfg.steps_per_env
        wall0 = time.perf_counter() - self.elapsed_s
        stop_reason = "iterations"
        wt = cfg.walk_test
        try:
            while self.iteration < cfg.iterations:
                try:
                    self.finished = 0
                    row = self.iterate()
                except NonFiniteError as exc:
                    last = f"{resume_path} (iteration {self.iteration})" if resume_path.is_file() else "none (it failed before the first)"
                    raise TrainError(f"phase '{self.plan.name}', iteration {self.iteration + 1}: {exc.what} is not finite "
                                     f"(NaN or Inf); the run stopped. Last good checkpoint: {last}", 3) from None
                self.iteration += 1
                row["samples"] = self.iteration * samples_per_it
                if wt.every and (self.iteration % wt.every == 0 or self.iteration == cfg.iterations):
                    res = walk_test(self.policy, self.plan.env, wt)
                    self.last_walk = {"iteration": self.iteration, "samples": row["samples"], **res}
                    row.update({"walk/vx": res["vx"], "walk/vy": res["vy"], "walk/falls": res["falls"],
                                "walk/walks": int(res["walks"])})
                    if res["walks"] and self.first_walk is None:
                        self.first_walk = {**self.last_walk, "minutes": round((time.perf_counter() - wall0) / 60, 2)}
                self.elapsed_s = time.perf_counter() - wall0
                row["wall_s"] = self.elapsed_s
                log.write(self.iteration, row)
                ckpt.save(self.snapshot(), resume_path)
                if self.iteration % cfg.checkpoint_every == 0:
                    ckpt.save(self.snapshot(), folder / f"ckpt_{self.iteration:06d}.pt")
                if self.progress is not None:
                    self.progress(self.plan.name, self.iteration, cfg.iterations, row)
                if wt.stop_when_walks and self.first_walk is not None:
                    stop_reason = "walks"
                    break
                if cfg.max_minutes is not None and self.elapsed_s >= 60 * cfg.max_minutes:
                    stop_reason = "max_minutes"
                    break
        except ckpt.CheckpointError as exc:
            raise TrainError(f"phase '{self.plan.name}': {exc}; the last good checkpoint is kept", 3) from None
        except OSError as exc:  # metrics or event files on a full or vanished disk
            raise TrainError(f"phase '{self.plan.name}': cannot write to {folder}: {exc.strerror or exc}; "
                             "the last good checkpoint is kept", 3) from None
        finally:
            log.close()
            self.env.close()
        summary = {
            "phase": self.plan.name, "algorithm": self.algorithm, "policy_spec": str(self.plan.policy),
            "iterations": self.iteration, "samples": self.iteration * samples_per_it,
            "minutes": round(self.elapsed_s / 60, 2), "stopped": stop_reason,
            "walks": self.first_walk is not None, "first_walk": self.first_walk, "last_walk": self.last_walk,
            "env": {"privileged": self.env.cfg.privileged},
        }
        try:
            ckpt.save(self.snapshot(), folder / f"ckpt_{self.iteration:06d}.pt")
            policy_io.save(folder / "policy", self.policy, self.plan.policy, summary, text=self.spec_text)
            (folder / "done.json").write_text(json.dumps(summary, indent=2) + "\n")
        except (ckpt.CheckpointError, OSError) as exc:
            raise TrainError(f"phase '{self.plan.name}': cannot write its result: {exc}", 3) from None
        return summary
