# resolved from specs/sma_adaptive.yaml (profile cpu, overrides [], seed 0)
snnspec: 1
kind: experiment
name: sma_adaptive
doc: 'Synaptic Motor Adaptation as it adapts on this quadruped (docs/training.md,
  section 3, "DT1" and "The effective e"): the policy does not observe its trunk velocity;
  an expert that reads e learns what knowing e is worth (A2C), and its use of e is
  distilled into a plastic policy whose input synapses move under the neuromodulators
  mu(e) (the library''s modulated_target rule); the estimator phi then estimates e
  from the (observation, action) history for the frozen mu. e is the effective one,
  (1, g Kp, g Kd, friction): only g Kp and g Kd act on the robot, so it is what phi
  can recover from the motion. The paper''s own recipe (A2C through a plastic layer
  3) is specs/sma_quadruped.yaml.

  '
policy: /work/s14/specs/sma_blind_nonplastic.yaml
seed: 0
env:
  episode_length_s: 20.0
  privileged: effective
phases:
  distill:
    algorithm: distill
    policy: /work/s14/specs/sma_blind_nonplastic.yaml
    teacher: /work/main/policies/mlp_a1_walk.pt
    num_envs: 1024
    steps_per_env: 24
    iterations: 80
    beta_iterations: 10
    epochs: 5
    max_minutes: 25
    actor:
      steps_per_input: 4
      reset: per_input
    walk_test:
      stop_when_walks: true
  pretrain:
    algorithm: ppo
    doc: PPO fine-tuning of the blind non-plastic SNN on flat ground at the nominal
      parameters
    policy: /work/s14/specs/sma_blind_nonplastic.yaml
    num_envs: 1024
    steps_per_env: 24
    iterations: 1500
    epochs: 5
    minibatches: 4
    lr: 0.001
    lr_schedule: decay
    lr_decay: 0.999
    entropy: 0.01
    actor_lr: 0.0001
    init_std: 0.3
    max_minutes: 30
    actor:
      steps_per_input: 4
      reset: per_input
    walk_test:
      stop_when_walks: true
  expert:
    algorithm: a2c
    doc: the blind expert, A2C with e read directly by h1
    policy: /work/s14/specs/sma_blind_expert.yaml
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
  sma:
    algorithm: distill
    doc: SMA phase 1, the expert distilled into the input-plastic policy through its
      plasticity
    policy: /work/s14/specs/sma_blind_target.yaml
    teacher: expert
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
        resampling_time_s: 5
    num_envs: 256
    steps_per_env: 30
    iterations: 300
    beta_iterations: 0
    action_noise: 0.1
    epochs: 1
    minibatches: 1
    lr: 0.003
    actor_lr: 3.0e-05
    init_std: 0.3
    max_minutes: 60
    actor:
      steps_per_input: 4
      reset: per_input
    walk_test:
      every: 50
      stop_when_walks: false
  estimator:
    algorithm: estimator
    doc: SMA phase 2, phi estimates e from the history for the frozen mu, on-policy
    policy: /work/s14/specs/sma_blind_estimator.yaml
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
