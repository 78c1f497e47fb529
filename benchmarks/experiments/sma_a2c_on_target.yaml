snnspec: 1
kind: experiment
name: sma_a2c_on_target
doc: >
  A probe for issue 14 (docs/training.md, "Teaching by the sighted walker", A2C on the adaptive pathway): SMA's phase 1 as the paper
  trains it (A2C, truncated BPTT over 30-step windows through the plastic synapses, the paper's learning rates
  and trace penalty), started from the committed distilled student policies/sma_adaptive_cpu (input-plastic
  synapses under mu(e)) instead of from the non-plastic base: does the policy gradient keep its use of e?
policy: ../../specs/sma_blind_target.yaml
seed: 3

env:
  episode_length_s: 20.0
  privileged: effective

phases:
  a2c:
    algorithm: a2c
    doc: A2C through the input-plastic synapses, from the distilled student
    policy: ../../specs/sma_blind_target.yaml
    start_from: ../../policies/sma_adaptive_cpu
    env:
      randomization: {motor_gain: {enabled: true}, kp: {enabled: true}, kd: {enabled: true}, friction: {enabled: true},
                      resampling_time_s: 5}
    num_envs: 256
    bptt: 30
    iterations: 300
    lr: 3.0e-4
    lr_decay: 0.999
    entropy: 0.005
    trace_penalty: 1.0e-2
    actor_lr: 3.0e-5
    init_std: 0.3
    actor: {steps_per_input: 4, reset: per_input}
    walk_test: {every: 50}
