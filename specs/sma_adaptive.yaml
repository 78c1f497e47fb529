snnspec: 1
kind: experiment
name: sma_adaptive
doc: >
  Synaptic Motor Adaptation as it adapts on this quadruped (docs/training.md, section 3, "DT1" and "The
  effective e"): the policy does not observe its trunk velocity; an expert that reads e learns what knowing
  e is worth (A2C), and its use of e is distilled into a plastic policy whose input synapses move under the
  neuromodulators mu(e) (the library's modulated_target rule); the estimator phi then estimates e from the
  (observation, action) history for the frozen mu. e is the effective one, (1, g Kp, g Kd, friction): only
  g Kp and g Kd act on the robot, so it is what phi can recover from the motion. The paper's own recipe (A2C
  through a plastic layer 3) is specs/sma_quadruped.yaml.

policy: sma_blind_nonplastic.yaml
# by default the recipe starts from the committed blind base B0 (policies/sma_blind_nonplastic_cpu): its expert
# learns a use of e on every seed tried, the from-scratch bases' do not (docs/training.md, "B0 on two more expert
# seeds"); seed 2 gives the expert, sma and estimator phases the seeds 2, 3, 4 of the committed
# policies/sma_adaptive_* (trained after the two base phases); --profile scratch trains the base first
seed: 2

env:
  episode_length_s: 20.0
  privileged: effective

phases:
  # behaviour cloning of the committed MLP walker (which observes base_lin_vel) into the blind SNN
  distill:
    algorithm: distill
    enabled: false
    policy: sma_blind_nonplastic.yaml
    teacher: ../policies/mlp_a1_walk.pt
    num_envs: 1024
    steps_per_env: 24
    iterations: 80
    beta_iterations: 10
    epochs: 5
    max_minutes: 25
    actor: {steps_per_input: 4, reset: per_input}
    # all 80 iterations: stopped at the first walk (50) the base walks slower (docs/training.md, "A longer blind base")
    walk_test: {stop_when_walks: false}

  pretrain:
    algorithm: ppo
    doc: PPO fine-tuning of the blind non-plastic SNN on flat ground at the nominal parameters
    enabled: false
    policy: sma_blind_nonplastic.yaml
    num_envs: 1024
    steps_per_env: 24
    iterations: 1500
    epochs: 5
    minibatches: 4
    lr: 1.0e-3
    lr_schedule: decay
    lr_decay: 0.999
    entropy: 0.01
    actor_lr: 1.0e-4
    init_std: 0.3
    max_minutes: 30
    actor: {steps_per_input: 4, reset: per_input}
    walk_test: {stop_when_walks: true}

  # the teacher: e projected onto h1 (zero at the start), A2C under randomisation with a parameter step every
  # 5 s, at 10x the plastic phases' learning rate (BE3 in docs/training.md)
  expert:
    algorithm: a2c
    doc: the blind expert, A2C with e read directly by h1
    policy: sma_blind_expert.yaml
    start_from: ../policies/sma_blind_nonplastic_cpu
    env:
      randomization: {motor_gain: {enabled: true}, kp: {enabled: true}, kd: {enabled: true}, friction: {enabled: true},
                      resampling_time_s: 5}
    num_envs: 256
    bptt: 30
    iterations: 300
    lr: 3.0e-3
    lr_decay: 0.999
    entropy: 0.005
    trace_penalty: 1.0e-2
    actor_lr: 3.0e-5
    init_std: 0.3
    actor: {steps_per_input: 4, reset: per_input}
    walk_test: {every: 50}

  # SMA phase 1 here: the expert's actions as the target, the loss through the plastic dynamics (truncated BPTT
  # over each 30-step window, the plastic state carried between windows), so mu learns to set dW
  sma:
    algorithm: distill
    doc: SMA phase 1, the expert distilled into the input-plastic policy through its plasticity
    policy: sma_blind_target.yaml
    teacher: expert
    start_from: ../policies/sma_blind_nonplastic_cpu
    env:
      randomization: {motor_gain: {enabled: true}, kp: {enabled: true}, kd: {enabled: true}, friction: {enabled: true},
                      resampling_time_s: 5}
    num_envs: 256
    steps_per_env: 30
    iterations: 300
    beta_iterations: 0
    action_noise: 0.1
    epochs: 1
    minibatches: 1
    lr: 3.0e-3
    actor_lr: 3.0e-5
    init_std: 0.3
    max_minutes: 60
    actor: {steps_per_input: 4, reset: per_input}
    walk_test: {every: 50, stop_when_walks: false}

  estimator:
    algorithm: estimator
    doc: SMA phase 2, phi estimates e from the history for the frozen mu, on-policy
    policy: sma_blind_estimator.yaml
    env:
      randomization: {motor_gain: {enabled: true}, kp: {enabled: true}, kd: {enabled: true}, friction: {enabled: true},
                      resampling_time_s: 5}
      history_len: 50
    num_envs: 256
    steps_per_env: 30
    iterations: 150
    lr: 5.0e-4
    init_std: 0.3
    actor: {steps_per_input: 4, reset: per_input}
    walk_test: {every: 50}

# the defaults are this 2-core machine's measured recipe (about 50 min from B0 at 2 threads, 1.5 h with --profile scratch)
default_profile: cpu

profiles:
  cpu: {}
  # the blind base from random weights first (distill, pretrain): it walks, but on the bases made so its expert
  # learns no use of e (docs/training.md, "A longer blind base" and "B0's lineage")
  scratch:
    seed: 0
    phases.distill.enabled: true
    phases.pretrain.enabled: true
    phases.expert.start_from: pretrain
    phases.sma.start_from: pretrain
  # every phase end to end, from scratch, in about a minute (CI)
  smoke:
    seed: 0
    phases.distill.enabled: true
    phases.pretrain.enabled: true
    phases.expert.start_from: pretrain
    phases.sma.start_from: pretrain
    env.episode_length_s: 2.0
    phases.distill.num_envs: 16
    phases.distill.steps_per_env: 8
    phases.distill.iterations: 2
    phases.distill.walk_test: {every: 2, robots: 4, seconds: 1.0, skip_s: 0.5, stop_when_walks: false}
    phases.pretrain.num_envs: 16
    phases.pretrain.steps_per_env: 8
    phases.pretrain.iterations: 2
    phases.pretrain.walk_test: {every: 2, robots: 4, seconds: 1.0, skip_s: 0.5, stop_when_walks: false}
    phases.expert.num_envs: 8
    phases.expert.bptt: 10
    phases.expert.iterations: 2
    phases.expert.walk_test: {every: 2, robots: 4, seconds: 1.0, skip_s: 0.5}
    phases.sma.num_envs: 8
    phases.sma.steps_per_env: 10
    phases.sma.iterations: 2
    phases.sma.walk_test: {every: 2, robots: 4, seconds: 1.0, skip_s: 0.5, stop_when_walks: false}
    phases.estimator.num_envs: 8
    phases.estimator.steps_per_env: 10
    phases.estimator.iterations: 2
    phases.estimator.walk_test: {every: 2, robots: 4, seconds: 1.0, skip_s: 0.5}
