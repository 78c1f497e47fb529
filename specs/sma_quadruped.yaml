snnspec: 1
kind: experiment
name: sma_quadruped
doc: >
  Synaptic Motor Adaptation on the A1-class quadruped: PPO pre-training of the non-plastic spiking policy,
  then SMA's A2C with truncated BPTT through the plastic layer (phase 1), then the estimator phi (phase 2).
  Defaults are the paper's appendix (shared/reference/FACTS.md); profiles size the run to a machine.

policy: sma_nonplastic.yaml
seed: 0

# Every EnvConfig field may be set here (snnspec/sim/config.py); the defaults are the paper's setting:
# flat ground, randomisation off, sensor noise on, 20-s episodes, legged_gym's command handling.
env:
  episode_length_s: 20.0

phases:
  # not the paper's: behaviour cloning (DAgger) of the committed MLP walker into the SNN before PPO, which the
  # spiking-control literature reports to converge much faster than SNN RL from scratch (docs/training.md)
  distill:
    algorithm: distill
    enabled: false
    policy: sma_nonplastic.yaml
    teacher: ../policies/mlp_a1_walk.pt
    num_envs: 1024
    steps_per_env: 24
    iterations: 60
    beta_iterations: 10
    actor: {steps_per_input: 4, reset: per_input}

  pretrain:
    algorithm: ppo
    doc: PPO pre-training of the non-plastic SNN (batch 25 x 10,000, 2,000 gradient steps)
    policy: sma_nonplastic.yaml
    num_envs: 10000
    steps_per_env: 25
    iterations: 2000
    epochs: 5
    minibatches: 4
    lr: 1.0e-3
    lr_schedule: decay
    lr_decay: 0.999
    clip: 0.2
    gamma: 0.99
    lam: 0.95
    entropy: 0.01
    max_grad_norm: 1.0

  sma:
    algorithm: a2c
    doc: SMA phase 1, A2C through the plastic synapses (batch 30 x 2,048, 5,000 gradient steps)
    policy: sma.yaml
    env:
      randomization: {motor_gain: {enabled: true}, kp: {enabled: true}, kd: {enabled: true}, friction: {enabled: true}}
    num_envs: 2048
    bptt: 30
    iterations: 5000
    lr: 3.0e-4
    lr_decay: 0.999
    entropy: 0.005
    trace_penalty: 1.0e-2
    # not the paper's: the pre-trained weights (W0 and the rest) move slower than mu and the rule's new parameters
    actor_lr: 3.0e-5
    init_std: 0.3
    # the pre-trained SNN's drive (4 network steps per control step, fresh membranes); the plastic state and
    # the schedule's step counter t carry across control steps and windows, reset at episode ends
    actor: {steps_per_input: 4, reset: per_input}
    walk_test: {every: 25}

  estimator:
    algorithm: estimator
    doc: SMA phase 2, the estimator phi regresses mu's modulators on-policy
    policy: sma_estimator.yaml
    env:
      randomization: {motor_gain: {enabled: true}, kp: {enabled: true}, kd: {enabled: true}, friction: {enabled: true}}
      history_len: 50
    num_envs: 2048
    steps_per_env: 30
    iterations: 1000
    lr: 5.0e-4
    init_std: 0.3
    actor: {steps_per_input: 4, reset: per_input}
    walk_test: {every: 25}

  # the plastic SNN without SMA (the adapt test's and Table 1's "plastic SNN"): the same plastic layer and
  # A2C, with learned constant modulators instead of mu(e)
  plastic:
    algorithm: a2c
    doc: the plastic baseline, A2C like phase 1 from the pre-trained SNN, constant modulators
    policy: sma_plastic.yaml
    start_from: pretrain
    env:
      randomization: {motor_gain: {enabled: true}, kp: {enabled: true}, kd: {enabled: true}, friction: {enabled: true}}
    num_envs: 2048
    bptt: 30
    iterations: 5000
    lr: 3.0e-4
    lr_decay: 0.999
    entropy: 0.005
    trace_penalty: 1.0e-2
    actor_lr: 3.0e-5
    init_std: 0.3
    actor: {steps_per_input: 4, reset: per_input}
    walk_test: {every: 25}

default_profile: cpu

profiles:
  paper: {}
  # this 2-core machine: 1,024 robots x 24 steps per iteration, stop at the first walk or after 30 minutes
  cpu:
    # the spiking actor learns here by distillation first (docs/training.md, section 2): 4 network steps per
    # control step from the fresh neuron state, then PPO fine-tuning at a small actor lr and action noise
    phases.distill.enabled: true
    phases.distill.epochs: 5
    phases.distill.iterations: 80
    phases.distill.max_minutes: 25
    phases.distill.walk_test.stop_when_walks: true
    phases.pretrain.actor: {steps_per_input: 4, reset: per_input}
    phases.pretrain.actor_lr: 1.0e-4
    phases.pretrain.init_std: 0.3
    phases.pretrain.num_envs: 1024
    phases.pretrain.steps_per_env: 24
    phases.pretrain.iterations: 1500
    phases.pretrain.max_minutes: 30
    phases.pretrain.walk_test.stop_when_walks: true
    # SMA's phases at 256 robots: about 5 s per A2C window (30 steps) here, 25 min per plastic phase
    phases.sma.num_envs: 256
    phases.sma.iterations: 300
    phases.sma.walk_test.every: 50
    phases.estimator.num_envs: 256
    phases.estimator.iterations: 150
    phases.estimator.walk_test.every: 50
    phases.plastic.num_envs: 256
    phases.plastic.iterations: 300
    phases.plastic.walk_test.every: 50
  # every phase end to end in about two minutes (CI)
  smoke:
    env.episode_length_s: 2.0
    phases.pretrain.num_envs: 16
    phases.pretrain.steps_per_env: 8
    phases.pretrain.iterations: 3
    phases.pretrain.checkpoint_every: 2
    phases.pretrain.walk_test: {every: 3, robots: 4, seconds: 1.0, skip_s: 0.5}
    phases.sma.num_envs: 8
    phases.sma.bptt: 10
    phases.sma.iterations: 2
    phases.sma.walk_test: {every: 2, robots: 4, seconds: 1.0, skip_s: 0.5}
    phases.estimator.num_envs: 8
    phases.estimator.steps_per_env: 10
    phases.estimator.iterations: 2
    phases.estimator.walk_test: {every: 2, robots: 4, seconds: 1.0, skip_s: 0.5}
    phases.plastic.num_envs: 8
    phases.plastic.bptt: 10
    phases.plastic.iterations: 2
    phases.plastic.walk_test: {every: 2, robots: 4, seconds: 1.0, skip_s: 0.5}
