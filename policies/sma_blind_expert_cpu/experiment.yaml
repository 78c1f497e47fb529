# resolved from specs/sma_quadruped.yaml (profile cpu, overrides ['phases.sma.policy=sma_expert.yaml', 'phases.sma.lr=3.0e-3', 'phases.sma.env.randomization.resampling_time_s=5'], seed 0)
snnspec: 1
kind: experiment
name: sma_quadruped
doc: 'Synaptic Motor Adaptation on the A1-class quadruped: PPO pre-training of the
  non-plastic spiking policy, then SMA''s A2C with truncated BPTT through the plastic
  layer (phase 1), then the estimator phi (phase 2). Defaults are the paper''s appendix
  (shared/reference/FACTS.md); profiles size the run to a machine.

  '
policy: /work/s14/specs/sma_nonplastic.yaml
seed: 0
env:
  episode_length_s: 20.0
phases:
  distill:
    algorithm: distill
    enabled: true
    policy: /work/s14/specs/sma_nonplastic.yaml
    teacher: /work/main/policies/mlp_a1_walk.pt
    num_envs: 1024
    steps_per_env: 24
    iterations: 80
    beta_iterations: 10
    actor:
      steps_per_input: 4
      reset: per_input
    epochs: 5
    max_minutes: 25
    walk_test:
      stop_when_walks: true
  pretrain:
    algorithm: ppo
    doc: PPO pre-training of the non-plastic SNN (batch 25 x 10,000, 2,000 gradient
      steps)
    policy: /work/s14/specs/sma_nonplastic.yaml
    num_envs: 1024
    steps_per_env: 24
    iterations: 1500
    epochs: 5
    minibatches: 4
    lr: 0.001
    lr_schedule: decay
    lr_decay: 0.999
    clip: 0.2
    gamma: 0.99
    lam: 0.95
    entropy: 0.01
    max_grad_norm: 1.0
    actor:
      steps_per_input: 4
      reset: per_input
    actor_lr: 0.0001
    init_std: 0.3
    max_minutes: 30
    walk_test:
      stop_when_walks: true
  sma:
    algorithm: a2c
    doc: SMA phase 1, A2C through the plastic synapses (batch 30 x 2,048, 5,000 gradient
      steps)
    policy: /work/s14/specs/sma_expert.yaml
    env:
      randomization:
        motor_gain:
          enabled: true
        kp:
          enabled: true
        kd:
          enabled: true
        friction:
          enabled: true
        resampling_time_s: 5
    num_envs: 256
    bptt: 30
    iterations: 300
    lr: 0.003
    lr_decay: 0.999
    entropy: 0.005
    trace_penalty: 0.01
    actor_lr: 3.0e-05
    init_std: 0.3
    actor:
      steps_per_input: 4
      reset: per_input
    walk_test:
      every: 50
  estimator:
    algorithm: estimator
    doc: SMA phase 2, the estimator phi regresses mu's modulators on-policy
    policy: /work/s14/specs/sma_estimator.yaml
    env:
      randomization:
        motor_gain:
          enabled: true
        kp:
          enabled: true
        kd:
          enabled: true
        friction:
          enabled: true
      history_len: 50
    num_envs: 256
    steps_per_env: 30
    iterations: 150
    lr: 0.0005
    init_std: 0.3
    actor:
      steps_per_input: 4
      reset: per_input
    walk_test:
      every: 50
  plastic:
    algorithm: a2c
    doc: the plastic baseline, A2C like phase 1 from the pre-trained SNN, constant
      modulators
    policy: /work/s14/specs/sma_plastic.yaml
    start_from: pretrain
    env:
      randomization:
        motor_gain:
          enabled: true
        kp:
          enabled: true
        kd:
          enabled: true
        friction:
          enabled: true
    num_envs: 256
    bptt: 30
    iterations: 300
    lr: 0.0003
    lr_decay: 0.999
    entropy: 0.005
    trace_penalty: 0.01
    actor_lr: 3.0e-05
    init_std: 0.3
    actor:
      steps_per_input: 4
      reset: per_input
    walk_test:
      every: 50
