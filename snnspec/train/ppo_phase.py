"""One PPO phase: collect a window from N robots, update, log, test, checkpoint; until its iterations, its time
budget or (``walk_test.stop_when_walks``) its first walk.

Collection runs the actor closed-loop, one ``step`` per control step, carrying its state and resetting a
robot's state the step after its episode ended; actions are a ~ N(mean, std^2) drawn from the phase's own
torch generator (on the CPU, whatever the device), so a resumed run draws the same noise. The critic's value
after the window bootstraps GAE (``rollout.py``); ``ppo.update`` does the rest.
"""

from __future__ import annotations

import math
import time
from collections import deque
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch

from snnspec.train import checkpoint as ckpt
from snnspec.train.experiment import PhasePlan
from snnspec.train.rollout import Rollout


class PPOPhaseRun:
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
        self.policy = ActorCritic(net, QuadrupedEnv.action_dim, self.cfg.init_std, Drive.of(self.cfg.actor))
        if start_from is not None:
            taken = policy_io.transfer(self.policy, start_from)
            echo(f"phase '{plan.name}': {len(taken)} tensors from {start_from}")
        actor, critic = self.policy.parameter_groups()
        self.optimizer = torch.optim.Adam([{"params": actor, "lr": self.cfg.actor_lr or self.cfg.lr, "name": "actor"},
                                           {"params": critic, "lr": self.cfg.lr, "name": "critic"}])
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

    # ------------------------------------------------------------------ checkpoints
    def _snapshot(self) -> dict[str, Any]:
        return {
            "phase": self.plan.name, "policy_spec": str(self.plan.policy), "iteration": self.iteration,
            "elapsed_s": self.elapsed_s, "policy": self.policy.state_dict(), "optimizer": self.optimizer.state_dict(),
            "generator": self.generator.get_state(), "env": self.env.snapshot(),
            "actor_state": {k: v.detach().cpu() for k, v in self.state.items()},
            "obs": self.obs.cpu(), "priv": self.priv.cpu(), "first_walk": self.first_walk, "last_walk": self.last_walk,
            "episodes": list(self.episodes),
        }

    def _restore(self, snap: dict[str, Any]) -> None:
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

    # ------------------------------------------------------------------ one iteration
    @torch.no_grad()
    def collect(self) -> tuple[Rollout, dict[str, Any]]:
        cfg, env, policy, dev = self.cfg, self.env, self.policy, self.device
        T, B = cfg.steps_per_env, cfg.num_envs
        data = Rollout.empty(T, B, env.obs_dim, env.privileged_dim, env.action_dim, dev)
        data.start_state = {k: v.clone() for k, v in self.state.items()}
        obs, priv, state = self.obs.to(dev), self.priv.to(dev), self.state
        std = policy.std
        terms = {k: 0.0 for k in self.terms}
        rates: dict[str, float] = {}
        finished = 0
        env_s = 0.0
        for t in range(T):
            mean, value, state, fr = policy.step(obs, priv, state, rates=bool(policy.spiking))
            if not bool(torch.isfinite(mean).all()):
                from snnspec.train.ppo import NonFiniteError

                raise NonFiniteError("the action mean (collection)")
            noise = torch.randn(mean.shape, generator=self.generator).to(dev)
            action = mean + std * noise
            data.obs[t], data.privileged[t], data.actions[t] = obs, priv, action
            data.mean[t], data.values[t] = mean, value
            data.log_prob[t] = policy.distribution(mean).log_prob(action).sum(-1)
            a = time.perf_counter()
            obs_n, priv_n, reward, terminated, truncated, info = env.step(action.to("cpu"))
            env_s += time.perf_counter() - a
            done = terminated | truncated
            data.rewards[t] = reward.to(dev)
            data.dones[t] = done.to(dev)
            data.timeouts[t] = truncated.to(dev)
            for k, v in info["reward_terms"].items():
                terms[k] += float(v.mean()) / T
            for k, v in fr.items():
                rates[k] = rates.get(k, 0.0) + v / T
            if bool(done.any()):
                state = policy.reset_rows(state, done.to(dev))
                ids = info["done_ids"]
                self.episodes.extend(zip(info["episode_return"][ids].tolist(), info["episode_length"][ids].tolist()))
                finished += len(ids)
            obs, priv = obs_n.to(dev), priv_n.to(dev)
        _, last_value, _, _ = policy.step(obs, priv, dict(state))
        data.finish(last_value, cfg.gamma, cfg.lam)
        self.obs, self.priv, self.state = obs, priv, state
        stats = {
            "return_mean": float(np.mean([e[0] for e in self.episodes])) if self.episodes else None,
            "episode_length": float(np.mean([e[1] for e in self.episodes])) if self.episodes else None,
            "episodes": finished,
            "reward_per_step": float(data.rewards.mean()),
            **{f"reward/{k}": v for k, v in terms.items()},
            **{f"rate/{k}": v for k, v in rates.items()},
            "time/env_s": env_s,
        }
        return data, stats

    def columns(self) -> list[str]:
        return (["samples", "return_mean", "episode_length", "episodes", "reward_per_step"]
                + [f"reward/{k}" for k in self.terms]
                + ["loss/policy", "loss/value", "entropy", "approx_kl", "clip_fraction", "lr", "lr_critic", "std"]
                + [f"rate/{p}" for p in self.policy.spiking]
                + ["walk/vx", "walk/vy", "walk/falls", "walk/walks",
                   "time/collect_s", "time/update_s", "time/env_s", "env_steps_per_s", "wall_s"])

    # ------------------------------------------------------------------ the phase
    def run(self) -> dict[str, Any]:
        from snnspec import policy as policy_io
        from snnspec.train import ppo
        from snnspec.train.metrics import MetricsLog
        from snnspec.train.runner import TrainError
        from snnspec.train.walk_test import walk_test

        cfg, folder = self.cfg, self.folder
        resume_path = folder / "checkpoint.pt"
        resumed = resume_path.is_file()
        if resumed:
            try:
                self._restore(ckpt.load(resume_path))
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
                a = time.perf_counter()
                try:
                    data, stats = self.collect()
                    b = time.perf_counter()
                    upd = ppo.update(self.policy, self.optimizer, data, cfg, self.generator)
                except ppo.NonFiniteError as exc:
                    last = f"{resume_path} (iteration {self.iteration})" if resume_path.is_file() else "none (it failed before the first)"
                    raise TrainError(f"phase '{self.plan.name}', iteration {self.iteration + 1}: {exc.what} is not finite "
                                     f"(NaN or Inf); the run stopped. Last good checkpoint: {last}", 3) from None
                c = time.perf_counter()
                if cfg.lr_schedule == "decay":
                    for g in self.optimizer.param_groups:
                        g["lr"] = max(cfg.lr_min, g["lr"] * cfg.lr_decay)
                self.iteration += 1
                row: dict[str, Any] = {**stats, "samples": self.iteration * samples_per_it,
                                       "loss/policy": upd.policy_loss, "loss/value": upd.value_loss,
                                       "entropy": upd.entropy, "approx_kl": upd.approx_kl,
                                       "clip_fraction": upd.clip_fraction, "lr": upd.lr, "std": upd.std,
                                       "lr_critic": float(self.optimizer.param_groups[1]["lr"]),
                                       "time/collect_s": b - a, "time/update_s": c - b,
                                       "env_steps_per_s": samples_per_it / max(b - a, 1e-9)}
                last_it = self.iteration == cfg.iterations
                if wt.every and (self.iteration % wt.every == 0 or last_it):
                    res = walk_test(self.policy, self.plan.env, wt)
                    self.last_walk = {"iteration": self.iteration, "samples": row["samples"], **res}
                    row.update({"walk/vx": res["vx"], "walk/vy": res["vy"], "walk/falls": res["falls"],
                                "walk/walks": int(res["walks"])})
                    if res["walks"] and self.first_walk is None:
                        self.first_walk = {**self.last_walk, "minutes": round((time.perf_counter() - wall0) / 60, 2)}
                self.elapsed_s = time.perf_counter() - wall0
                row["wall_s"] = self.elapsed_s
                log.write(self.iteration, row)
                ckpt.save(self._snapshot(), resume_path)
                if self.iteration % cfg.checkpoint_every == 0:
                    ckpt.save(self._snapshot(), folder / f"ckpt_{self.iteration:06d}.pt")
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
            "phase": self.plan.name, "algorithm": "ppo", "policy_spec": str(self.plan.policy),
            "iterations": self.iteration, "samples": self.iteration * samples_per_it,
            "minutes": round(self.elapsed_s / 60, 2), "stopped": stop_reason,
            "walks": self.first_walk is not None, "first_walk": self.first_walk, "last_walk": self.last_walk,
        }
        try:
            ckpt.save(self._snapshot(), folder / f"ckpt_{self.iteration:06d}.pt")
            policy_io.save(folder / "policy", self.policy, self.plan.policy, summary)
            import json

            (folder / "done.json").write_text(json.dumps(summary, indent=2) + "\n")
        except (ckpt.CheckpointError, OSError) as exc:
            raise TrainError(f"phase '{self.plan.name}': cannot write its result: {exc}", 3) from None
        return summary


def finite(x: float | None) -> bool:
    return x is not None and math.isfinite(x)
