snnspec: 1
kind: experiment
name: sma_distilled_expert
doc: >
  A probe for issue 14 (docs/training.md, "Teaching by the sighted walker", DX): the blind expert that reads
  e (sma_blind_expert.yaml: e projected onto h1) taught by DAgger from the MLP walker, which sees its trunk
  velocity, under randomisation with a parameter step every 5 s, instead of learning its use of e by A2C. It
  starts from the committed B0; --start-from gives another blind base (e.g. a run's pretrain/policy). The base's
  weights learn at actor_lr, e -> h1 at lr.
policy: ../../specs/sma_blind_expert.yaml
seed: 2

env:
  episode_length_s: 20.0
  privileged: effective

phases:
  expert:
    algorithm: distill
    doc: the blind expert, taught by the sighted MLP walker on its own states
    policy: ../../specs/sma_blind_expert.yaml
    teacher: ../../policies/mlp_a1_walk.pt
    start_from: ../../policies/sma_blind_nonplastic_cpu
    env:
      randomization: {motor_gain: {enabled: true}, kp: {enabled: true}, kd: {enabled: true}, friction: {enabled: true},
                      resampling_time_s: 5}
    num_envs: 256
    steps_per_env: 30
    iterations: 150
    beta_iterations: 0
    epochs: 5
    lr: 3.0e-3
    actor_lr: 3.0e-5
    init_std: 0.3
    actor: {steps_per_input: 4, reset: per_input}
    walk_test: {every: 50, stop_when_walks: false}
