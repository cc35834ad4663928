# The pipeline. Stage commands call the `pregrasp` CLI; all tunables live in params.yaml.
stages:
  assets:
    cmd: pregrasp assets prepare --params params.yaml --out data/assets
    deps:
      - manifests/objects
      - pregrasp/assets
      - pregrasp/geometry
      - pregrasp/hand
    params:
      - profile
      - processing
      - profiles
    outs:
      - data/assets/summary.json
    metrics:
      - data/assets/timings.json:
          cache: false
  datagen:
    cmd: pregrasp datagen --params params.yaml --out data/datagen
    deps:
      - data/assets/summary.json
      - manifests/objects
      - datagen
      - pregrasp/feasibility
      - pregrasp/hand
      - pregrasp/geometry
    params:
      - profile
      - datagen
      - profiles
      - processing
    outs:
      - data/datagen:
          persist: true
  train_cvae:
    cmd: pregrasp train cvae --params params.yaml --dataset data/datagen --out data/train/cvae
    deps:
      - data/datagen/dataset.json
      - train
      - datagen/grasp_check.py
      - datagen/surface_projection.py
      - datagen/grasp_refine.py
      - datagen/cell.py
      - datagen/grasp_library.py
    params:
      - profile
      - profiles
      - train
    outs:
      - data/train/cvae/cvae_thumb.ckpt
      - data/train/cvae/cvae_index.ckpt
      - data/train/cvae/cvae_both.ckpt
    metrics:
      - data/train/cvae/metrics.json:
          cache: false
  score_labels:
    cmd: pregrasp train labels --params params.yaml --dataset data/datagen --cvae data/train/cvae --out data/train/labels
    deps:
      - data/datagen/dataset.json
      - data/train/cvae/metrics.json
      - train/score_labels.py
      - train/label_mining.py
      - train/completion.py
      - train/cascade.py
      - train/latent_scale.py
      - train/hand_fk.py
      - train/lit_cvae.py
      - train/cvae.py
      - train/contact_frame.py
      - train/principal_frame.py
      - train/pointnet2.py
      - train/point_ops.py
      - train/clouds.py
      - train/object_clouds.py
      - datagen/cell.py
      - datagen/grasp_check.py
      - datagen/grasp_refine.py
      - datagen/grasp_library.py
      - datagen/surface_projection.py
      - datagen/contexts.py
      - datagen/state_contexts.py
      - pregrasp/feasibility
      - pregrasp/hand
    params:
      - profile
      - profiles
      - train
    outs:
      - data/train/labels:
          persist: true
  pretrain_encoder:
    cmd: pregrasp train pretrain --params params.yaml --dataset data/datagen --out data/train/pretrain
    deps:
      - data/datagen/dataset.json
      - train/pretrain_stage.py
      - train/lit_pretrain.py
      - train/pointnet2.py
    params:
      - profile
      - profiles
      - train
    outs:
      - data/train/pretrain/encoder_xyz_sdf.ckpt
      - data/train/pretrain/encoder_xyz.ckpt
      - data/train/pretrain/encoder_sdf.ckpt
    metrics:
      - data/train/pretrain/metrics.json:
          cache: false
  train_score_first:
    # the first round: only the variant the mining round ranks conditions with (train.mining.variant)
    cmd: pregrasp train score --params params.yaml --labels data/train/labels --pretrain data/train/pretrain --for-mining --out data/train/score_first
    deps:
      - data/train/labels
      - data/train/pretrain/encoder_xyz_sdf.ckpt
      - train/score_stage.py
      - train/lit_score.py
      - train/score_net.py
    params:
      - profile
      - profiles
      - train
    outs:
      - data/train/score_first
  score_labels_mined:
    # hard negatives: label where the first-round score function is most confident (train/label_mining.py)
    cmd: pregrasp train labels --params params.yaml --dataset data/datagen --cvae data/train/cvae --score data/train/score_first --out data/train/labels_mined
    deps:
      - data/datagen/dataset.json
      - data/train/cvae/metrics.json
      - data/train/score_first
      - train/score_labels.py
      - train/label_mining.py
      - train/completion.py
      - train/cascade.py
      - train/latent_scale.py
      - train/hand_fk.py
      - train/lit_cvae.py
      - train/cvae.py
      - train/contact_frame.py
      - train/principal_frame.py
      - train/pointnet2.py
      - train/point_ops.py
      - train/clouds.py
      - train/object_clouds.py
      - datagen/cell.py
      - datagen/grasp_check.py
      - datagen/grasp_refine.py
      - datagen/grasp_library.py
      - datagen/surface_projection.py
      - datagen/contexts.py
      - datagen/state_contexts.py
      - pregrasp/feasibility
      - pregrasp/hand
    params:
      - profile
      - profiles
      - train
    outs:
      - data/train/labels_mined:
          persist: true
  train_score:
    cmd: pregrasp train score --params params.yaml --labels data/train/labels data/train/labels_mined --pretrain data/train/pretrain --out data/train/score
    deps:
      - data/train/labels
      - data/train/labels_mined
      - data/train/pretrain/encoder_xyz_sdf.ckpt
      - data/train/pretrain/encoder_xyz.ckpt
      - data/train/pretrain/encoder_sdf.ckpt
      - train/score_stage.py
      - train/lit_score.py
      - train/score_net.py
    params:
      - profile
      - profiles
      - train
    outs:
      - data/train/score/score_full.ckpt
      - data/train/score/score_no_sdf.ckpt
      - data/train/score/score_no_shape.ckpt
      - data/train/score/score_no_pretrain.ckpt
    metrics:
      - data/train/score/metrics.json:
          cache: false
  plan:
    cmd: pregrasp plan-stage --params params.yaml --models data/train --dataset data/datagen --out data/plan
    deps:
      - data/train/cvae/metrics.json
      - data/train/score/metrics.json
      - data/train/labels/labels.json
      - data/train/labels_mined/labels.json
      - plan
      - manifests/scenarios
    params:
      - profile
      - profiles
      - plan
    outs:
      - data/plan:
          persist: true
  report:
    cmd: pregrasp eval report --runs data/plan --out data/report
    deps:
      - data/plan
      - eval
    outs:
      - data/report/report.md
      - data/report/report.html
      - data/report/r_suc.png
      - data/report/n_path.png
      - data/report/runtime.png
      - data/report/main.mcap
  experiments:
    # the profile's eval.experiments (smoke: the ablation on food_container, one seed), resumable,
    # then every experiment's table beside the paper's
    cmd:
      - pregrasp eval run --params params.yaml --models data/train --dataset data/datagen --out data/experiments
      - pregrasp eval tables --experiments-dir data/experiments --out data/tables
    deps:
      - data/train/cvae/metrics.json
      - data/train/score/metrics.json
      - data/train/labels/labels.json
      - data/train/labels_mined/labels.json
      - plan
      - eval
      - manifests/scenarios
      - manifests/experiments
    params:
      - profile
      - profiles
      - plan
      - eval
    outs:
      - data/experiments:
          persist: true
      - data/tables
