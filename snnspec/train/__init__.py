"""The trainer behind ``snnspec train``: experiment specs (``experiment.py``), PPO for stateful actors
(``ppo.py`` over ``rollout.py``, ``trajectories.py``, ``actor_critic.py``), one phase's loop (``ppo_phase.py``),
the run directory and its phases (``runner.py``), checkpoints, metrics and the walk test."""
