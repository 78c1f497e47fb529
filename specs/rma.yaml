snnspec: 1
name: rma
doc: >
  The RMA / ROA baseline: an ANN policy pi(x, z) with an 8-dimensional extrinsics input z. In phase 1
  (and for the expert) z = mu(e) from the privileged vector; the estimator phi predicts z from a 10-step
  history of (observation, action) pairs. ROA trains both jointly with
  lambda * |z_mu - sg(z_phi)| + |sg(z_mu) - z_phi|. At deployment the trainer feeds pi with phi instead of mu.

network:
  inputs:
    obs:
      size: 48
      doc: proprioceptive observation x(t) (same layout as specs/sma.yaml)
    history:
      size: 60
      history: 10
      doc: window of the last 10 (observation, action) pairs
    privileged:
      size: 4
      doc: privileged vector e(t)

  modules:
    mu:
      kind: mlp
      from: privileged
      hidden: [256, 128]
      size: 8
      doc: extrinsics encoder mu(e) -> z
    phi:
      kind: mlp
      from: history
      hidden: [256, 128]
      size: 8
      doc: extrinsics estimator phi(history) -> z_hat
    policy:
      kind: mlp
      from: [obs, mu]
      hidden: [512, 256, 128]
      size: 12
      doc: base policy pi(x, z)
    critic:
      kind: mlp
      from: [obs, privileged]
      hidden: [512, 256, 128]
      size: 1

  outputs:
    action: policy
    value: critic
    extrinsics: mu
    extrinsics_estimate: phi
