# All pipeline tunables. One switch picks the profile: `profile` below (or env PREGRASP_PROFILE,
# or `dvc exp run -S profile=paper`). Sections outside `profiles` are shared; a profile's
# sections override them key by key.
profile: smoke

executor:
  backend: local        # serial | local | ray (the ray extra; or --ray-address on datagen, train labels, plan-stage)
  workers: 2            # worker processes for the local backend; CPUs of a local Ray instance
  ray_address: null     # ray backend: null or local (a private instance), auto (this machine's cluster),
                        # HOST:PORT or ray://HOST:PORT (a remote cluster)

processing:
  n_points: 2048        # surface points per object
  graph_faces_min: 30   # contact-graph mesh size, paper Algorithm 1
  graph_faces_max: 50
  hausdorff_samples: 4000
  seed: 0
  coacd:
    threshold: 0.05     # concavity threshold (fraction of bbox diagonal)
    max_convex_hull: 16
    preprocess_resolution: 40
    input_faces: 4000
    seed: 0

datagen:
  seed: 0               # root seed; each (object, context, scale) cell derives its own from it
  mu: 0.5               # friction coefficient of the wrench-closure test
  f_min_N: 0.5          # minimum inward normal force per contact, newtons
  contexts: [table, wall, slot, edge, shelf]
  scales: [[1.0, 1.0, 1.0]]   # per-axis object scales
  grasps_per_cell: 20   # certified grasps wanted per (object, context, scale)
  max_attempts_per_cell: 3000   # perturbation-walk candidates per cell (seed search has its own round budget)
  n_seeds: 3            # distinct seed grasps found automatically per cell
  seed_rounds: 90       # seed-search rounds at most (64 candidates each); paper: first seeds came as late as round 77
  perturb_radius_m: 0.015
  seed_library:          # grasps of these objects' cells in this context (computed first) seed the cells that
    objects: []          # find none in their own object's earlier contexts, turned and stretched onto them
    context: table       # (datagen/seed_library.py); held-out objects do not belong here
    seeds: 3             # distinct library seeds per cell
  symmetry_fraction: 0.25   # walk candidates that are pool grasps turned by a bounding-box symmetry (datagen/generation.py)
  ik:
    restarts: 16
    iterations: 120       # damped least-squares iterations, at most
    stage_iterations: 20  # a row is checked every this many iterations and retired once it passes
    hopeless_after: 20    # then a row is dropped when a tip is > hopeless_tip_factor tip tolerances off or
    hopeless_tip_factor: 1.0        # (at that stage) the hand is in an obstacle
    hopeless_penetration_after: 40  # and here when the hand is this many penetration tolerances in the object
    hopeless_penetration_factor: 2.5
    walk_penetration_factor: 1.5    # the same in the perturbation walk
    tip_tolerance_m: 0.005
    pad_angle_deg: 60.0
    penetration_tolerance_m: 0.002

train:
  seed: 0
  accelerator: cpu      # cpu | gpu | auto (CPU is the reference; seeded reruns are identical there)
  cloud_points: 512     # object points per cloud fed to the encoders
  encoder:              # PointNet++ (reference.md: SA 128 centres, then 32, then global)
    sa1_centres: 128
    sa1_radius_m: 0.04
    sa1_neighbours: 16
    sa1_mlp: [32, 32, 64]
    sa2_centres: 32
    sa2_radius_m: 0.08
    sa2_neighbours: 16
    sa2_mlp: [64, 64, 128]
    global_mlp: [128, 256]
    centred: true         # encode clouds relative to their mean: object frames sit anywhere (train/pointnet2.py)
  cvae:
    latent: 3
    hidden: [256, 256]
    kl_weight: 0.01
    tip_weight: 10.0
    predict_absent: true  # also predict the absent one of thumb/index: g_phi outputs all five (train/cvae.py)
    relative: false       # predict offsets from the given fingers, not object-frame positions (measured: no gain)
    principal_frame: false   # complete in the cloud's principal frame (train/principal_frame.py; measured: no gain)
    rotation_augment: none   # none | z | so3: turn each training batch (train/rotations.py; so3 measured: worse)
    contact_frame: true      # condition and predict in the frame at the given finger's contact (train/contact_frame.py)
    object_code: true        # with it, also the object's encoding (else the depth map from the contact only)
    frame_axis: z            # one finger given: the frame's x from the object's z, not the cloud's principal axis (README: Models)
    lr: 0.001
    batch: 64
    epochs: 40
    holdout_objects: [036_wood_block]   # never trained on: the "unseen objects" rate
    holdout_fraction: 0.1               # of the other grasps: the "seen objects" rate
    samples: 20                         # completions per condition (paper: 20)
    eval_grasps_per_cell: 4
    eval_max_grasps: 60                 # per split, drawn at random from those
    check_restarts: 16                  # IK starts per completion check
    # fine-tuning (README: Models, "Fine-tune instead of refitting"); absent keys keep the generators' hash:
    # init_from: data/paper/models/cvae  # start from these generators' weights (same architecture)
    # focus_objects: [strip]             # objects whose grasps are repeated in every epoch ...
    # focus_repeat: 10                   # ... this many times
  completion_check:       # how completions are certified (train/completion.py): metrics, labels, planner
    candidates: 16        # IK restarts, closest first, that get the collision checks (all of them here)
    exposed: true         # project fingertips onto the surface clear of obstacles only
    projection: mesh      # onto the mesh's closest point (samples: the nearest random surface sample; datagen/grasp_check.py)
    refine: false         # slide predicted fingers to where the hand reaches first (datagen/grasp_refine.py)
  labels:
    closure: any3         # a label counts completions the planner would accept (paper 4.2: any 3 fingers)
    per_cell: 12          # labelled (thumb, index) conditions per context cell
    completions: 20       # P of the paper
    from_dataset: 0.5     # fraction of conditions taken from dataset grasps (rest: random surface points)
    free_context: true    # also label every (object, scale) with no environment (the s_n input)
    states: []            # and in these in-between states, NAME@VALUE: edge@0.5 (half over a table edge),
                          # tilt@30 (pivoted 30 deg out of a packed row), flat@0.2 (lying on its largest
                          # face, a fifth over a table edge); datagen/state_contexts.py
    state_grasps: dataset # a state cell's grasp-drawn conditions: dataset (the object's, all contexts) or
    state_seeds: 3        # certified (this many grasps the seed search certifies in the state)
    state_per_cell: null  # conditions per state cell (null: per_cell)
    check_restarts: 16
  mining:                 # a hard-negative label round (train/label_mining.py): `train labels --score DIR`
    per_cell: 6           # conditions labelled per cell: those the score function ranks highest ...
    candidates: 4096      # ... among this many random ones in the cell's context
    variant: full         # the score variant mined (the planner's)
    min_spacing_m: 0.01   # picked conditions at least this far apart
    balanced: true        # the modes take turns (one ranking over all made the score shun two-finger grasps)
  pretrain:
    queries_per_cloud: 64
    clouds_per_context: 4   # point subsets (and query sets) per object, scale and context
    epochs: 60
    batch: 8
    lr: 0.001
  score:
    variants: [full, no_sdf, no_shape, no_pretrain]
    hidden: [512, 512, 256]
    local: {enabled: true, radius_m: 0.03, neighbours: 16, mlp: [32, 64]}   # contact-local features (train/score_net.py)
    epochs: 60
    batch: 32
    lr: 0.001
    holdout_fraction: 0.2

plan:
  scenarios: [bookshelf, ruler, keyboard, cardboard, plate, food_container, spice_rack, pencil_box]
  seeds: [0, 1, 2]
  score_variant: full
  top_percent: 10       # keep nodes in the top 10 % of s_c or s_n (Algorithm 1's M)
  reach_gate: true      # thumb-index pairs wider than the dataset's widest grasp score 0 (plan/score_function.py)
  reach_margin: 0.1     # ... widened by this fraction
  closure_prior: {enabled: true, samples: 4, exposed: true, reach: true, laplace: true}   # rank by f_theta x the exact spacing + wrench part of a label (plan/closure_prior.py)
  n_stages: 2           # N contact stages per path
  path: null            # a hand-picked path instead of the graph's: [[thumb, index] triangle per stage, ...] (plan/planner.py given_path)
  knot_frame: world     # world | object: a later stage's knot offsets turned with the object (plan/rollout.py)
  budget_paths: 10      # paths tried before giving up
  distinct_ends: true   # the budget's paths end in distinct nodes (plan/paths.py)
  first_stage_modes: false   # Eq. 2's s_c(v_1) over the modes the first stage may use (plan/paths.py first_term)
  first_stage_gate: true     # that term only decides whether a path may start (V_c per first stage); the ranking stays Eq. 2's
  steps_per_stage: 50   # physics steps per stage at 250 Hz
  settle_steps: 50      # then the fingers hold their last targets this long before the final state (plan/rollout.py)
  knots: 7              # K control changes per stage per finger
  completions: 20       # latent samples of the generator (paper: 20)
  completion_check: null   # keys of train.completion_check for the planner's completions only ({refine: true})
  verify_rollouts: 1    # > 1: complete this many of MPPI's cheapest rollouts, keep the best (plan/planner.py best_verified)
  final_placement: 0    # > 0: where a path's own contacts complete nothing, this many score-ranked placements one more stage allows (plan/final_placement.py)
  rollout_worlds: 2     # MPPI's rollout i runs in world i mod this (plan/rollout_worlds.py): part of the method
  rollout_processes: auto   # processes simulating those worlds, the planner's included; auto: the CPUs shared among
                            # the plans run at once, at most rollout_worlds; the plan does not depend on it
  check_restarts: 16
  require_physical: true   # a path counts only if its trajectory passes the physical checks (plan/certification.py)
  graph_clear_placements: true   # in-context node queries with a fingertip inside an obstacle score 0 (plan/contact_graph.py)
  diversity: false      # true: keep going after the first success and report every distinct one
  fingertip: {radius_m: 0.01, mass_kg: 0.03, k_N_per_m: 50.0, damping_N_s_per_m: 2.0, force_cap_N: 20.0,
              max_speed_m_s: 0.5,   # in free flight only (uncapped tips reached 2 m/s and landed 6-20 mm deep in the object); never caps a push
              friction_mu: 1.0}     # the pads' (skin on card); null: the object's, and no pad can drag a flat one
  mppi: {samples: 64, iterations: 5, temperature: 5.0, noise_m: 0.03, bary_noise: 0.7, press_m: 0.04,
         lost_penalty: 0.5, speed_penalty: 2.0,   # speed_penalty: per m/s of final object speed
         drag_m: 0.0,   # ramped drag noise per stage and finger (plan/mppi.py; 0.08 measured: tips more, solves nothing)
         restarts: 1}   # independent MPPI runs per path, the cheapest rollout kept (the public implementation: 3)
  certification: {max_penetration_m: 0.005, max_energy_gain_J: 0.0001, max_final_speed_m_s: 0.05,
                  max_replay_error_m: 0.000001}
  motion:               # hand motion synthesis (paper 4.4), plan/motion_config.py
    enabled: true
    order: reverse      # reverse (paper) | forward (the Figure 7 comparison)
    frame_stride: 5     # animation frame every 5 physics steps, plus the keyframes
    attempts: 6         # IK starts per frame before a tolerance is loosened
    iterations: 80
    prior_weight: 0.05  # pull of in-between frames towards the keyframe interpolation
    clearance_m: 0.01   # fingers not in contact are pushed this far out of the object

eval:                   # experiments: manifests/experiments/<name>.yaml, one paper table each
  experiments: [sanity, ladder, topple, main, scale, ablation, ik_order, baseline]   # what `pregrasp eval run` runs without --experiment
  seeds: null           # seeds of every run; null: each manifest's (paper: [0, 1, 2])
  budget_paths: null    # paths tried per run; null: each manifest's (paper: 10)
  scenarios: null       # null: every cell; else only the cells of these scenarios

profiles:
  smoke:                # minutes on 2 cores: CI and `make demo`
    assets:
      objects: [003_cracker_box, 013_apple, 036_wood_block, 040_large_marker, 011_banana, book, marker]
    datagen:
      objects: [013_apple, 003_cracker_box, 036_wood_block]
      contexts: [table, wall]
      grasps_per_cell: 20
      seed_library: {objects: [013_apple]}
    train:
      cvae: {epochs: 80, batch: 32, eval_grasps_per_cell: 2}
      labels: {per_cell: 8}
      pretrain: {epochs: 30}
      score: {epochs: 60}
    plan:
      scenarios: [food_container]
      seeds: [0]
      budget_paths: 3
      mppi: {samples: 16, iterations: 3}
    eval:               # a small version of one table: the ablation on food_container, one seed
      experiments: [ablation]
      seeds: [0]
      budget_paths: 3
      scenarios: [food_container]
  paper:                # the full reproduction
    assets:
      objects: all
    datagen:
      objects: [002_master_chef_can, 003_cracker_box, 004_sugar_box, 008_pudding_box, 010_potted_meat_can,
                011_banana, 013_apple, 014_lemon, 017_orange, 021_bleach_cleanser, 036_wood_block,
                040_large_marker, 055_baseball, 056_tennis_ball, 061_foam_brick, 077_rubiks_cube,
                slab_large, box_wide, box_tall, cylinder_tall]   # larger than any YCB object (README: Objects)
      seed_library:
        objects: [002_master_chef_can, 004_sugar_box, 010_potted_meat_can, 013_apple, 021_bleach_cleanser,
                  056_tennis_ball, 061_foam_brick, cylinder_tall]
      contexts: [table, wall, slot, edge, shelf, lying, lying_edge]   # the last two on their largest face (datagen/contexts.py)
      scales: [[1.0, 1.0, 1.0], [0.75, 0.75, 0.75], [0.5, 1.0, 1.0], [1.0, 0.5, 1.0], [1.0, 1.0, 0.5]]
      grasps_per_cell: 160
    train:                # sized for 2 cores (timings in the training note)
      cvae: {batch: 512, epochs: 40, lr_schedule: cosine, hidden: [512, 512], eval_grasps_per_cell: 1,
             holdout_objects: [036_wood_block, 017_orange]}
      labels: {per_cell: 10}   # states: [edge@0.0, edge@0.5, tilt@15, tilt@30] measured no steady gain (README)
      pretrain: {batch: 32, epochs: 20, clouds_per_context: 2}
      score: {batch: 128, epochs: 40}
    eval:
      seeds: [0, 1, 2]
      budget_paths: 10
