# Set-up and entry points. Everything installs from this repository's own files and the
# package registries; no manual step.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp

.PHONY: help install assets demo paper-models states-round poses-round tables retrain test test-slow bench clean

help:
	@echo "make demo       small end-to-end pipeline run (smoke profile)"
	@echo "make paper-models  the paper profile's dataset and the models the planner uses (about 2 h 10 min on 2 cores)"
	@echo "make states-round  after paper-models: a hard-negative and an on-policy label round, the score refitted (about 50 min)"
	@echo "make poses-round   after states-round: labels along the ladder scenes' slides, the score refitted on four label sets (about 12 min)"
	@echo "make tables     the paper's experiments (Tables 1-3, IK order, baseline) with the paper profile"
	@echo "make retrain    after adding manifests/objects/<id>.yaml: new shards and labels, retrained models"
	@echo "make test       the test suite (default markers: not slow)"
	@echo "make test-slow  the slow tests too"
	@echo "make bench      benchmarks (JSON under bench/)"
	@echo "make assets     fetch and build the hand description"

$(STAMP): pyproject.toml
	@$(PYTHON) -c 'import sys; assert sys.version_info[:2] == (3, 11), "Python 3.11 is required, found " + sys.version.split()[0]'
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --disable-pip-version-check uv
	# torch first, with pip: it takes the CPU build where the machine provides one (uv would fetch
	# the multi-GB CUDA build from PyPI); the exact pin then satisfies the 'train' extra as is
	$(BIN)/python -m pip install -q --disable-pip-version-check torch==2.13.0
	$(BIN)/uv pip install --python $(BIN)/python -q -e '.[dev]'
	@touch $(STAMP)

install: $(STAMP)

assets: $(STAMP)
	$(BIN)/pregrasp assets fetch

demo: assets
	@test -d .dvc || $(BIN)/dvc init -q --no-scm
	PATH="$(CURDIR)/$(BIN):$$PATH" $(BIN)/dvc repro
	@echo "demo outputs: $(CURDIR)/data/"
	@echo "  assets summary:  data/assets/summary.json"
	@echo "  grasp dataset:   data/datagen/dataset.json (load with datagen.dataset.load_dataset('data/datagen'))"
	@echo "  models:          data/train/{cvae,pretrain,score}/*.ckpt (load with train.checkpoint.load_model)"
	@echo "  model metrics:   data/train/*/metrics.json"
	@echo "  plans:           data/plan/summary.json, data/plan/<scenario>/seed<S>/{metrics.json,trajectory.npz}"
	@echo "  report:          data/report/report.md and report.html (main table beside the paper's, plots), data/report/main.mcap"
	@echo "  experiments:     data/tables/report.md and report.html (smoke: the ablation on food_container), PNGs, <name>.mcap"

# The paper profile's dataset and the models the planner uses, without DVC: datagen, then the three
# generators (one process per mode, one thread each) beside the encoder pretraining, the score
# labels, and the planner's score variant alone (`--for-mining`: the others are for the ablation).
# Resumable: datagen and the labels resume their cells, a finished fit is not redone. Then:
# make tables MODELS=$(PAPER_OUT)/models DATASET=$(PAPER_OUT)/dataset
PAPER_OUT ?= data/paper
# MODELS_PROFILE=smoke: the same chain in minutes (a check of the target)
MODELS_PROFILE ?= paper
paper-models: assets
	@mkdir -p $(PAPER_OUT)/done
	$(BIN)/pregrasp datagen --profile $(MODELS_PROFILE) --out $(PAPER_OUT)/dataset
	OMP_NUM_THREADS=1 MKL_NUM_THREADS=1; export OMP_NUM_THREADS MKL_NUM_THREADS; pids=""; \
	for m in thumb index both; do \
	  test -f $(PAPER_OUT)/done/cvae_$$m || { $(BIN)/pregrasp train cvae --profile $(MODELS_PROFILE) --dataset $(PAPER_OUT)/dataset \
	    --out $(PAPER_OUT)/models/cvae --modes $$m > $(PAPER_OUT)/cvae_$$m.log 2>&1 && touch $(PAPER_OUT)/done/cvae_$$m; } & pids="$$pids $$!"; \
	done; \
	test -f $(PAPER_OUT)/done/pretrain || { $(BIN)/pregrasp train pretrain --profile $(MODELS_PROFILE) --dataset $(PAPER_OUT)/dataset \
	  --out $(PAPER_OUT)/models/pretrain > $(PAPER_OUT)/pretrain.log 2>&1 && touch $(PAPER_OUT)/done/pretrain; } & pids="$$pids $$!"; \
	for p in $$pids; do wait $$p || { echo "a fit failed: see $(PAPER_OUT)/*.log"; exit 1; }; done
	$(BIN)/pregrasp train labels --profile $(MODELS_PROFILE) --dataset $(PAPER_OUT)/dataset --cvae $(PAPER_OUT)/models/cvae \
		--out $(PAPER_OUT)/models/labels
	test -f $(PAPER_OUT)/done/score || { $(BIN)/pregrasp train score --profile $(MODELS_PROFILE) --labels $(PAPER_OUT)/models/labels \
		--pretrain $(PAPER_OUT)/models/pretrain --for-mining --out $(PAPER_OUT)/models/score && touch $(PAPER_OUT)/done/score; }

# Two more label rounds on that chain, and the score fitted on all three label sets into
# $(PAPER_OUT)/models_states (the generators, pretraining and labels linked from models/): a
# hard-negative round at the datagen cells (train/label_mining.py: where the first score is most
# confident), and an on-policy round (plan/state_labels.py): the training-object scenes
# (experiments sanity and ladder) planned with the first score at seeds no table uses, and the
# states their runs reach (each stage start and path end) labelled with the planner's own
# completion check. About 50 min on 2 cores; resumable (label cells, plan runs and states are
# kept). Then: make tables MODELS=$(PAPER_OUT)/models_states DATASET=$(PAPER_OUT)/dataset
STATE_SEEDS ?= 10,11,12
states-round: assets
	$(BIN)/pregrasp train labels --profile paper --dataset $(PAPER_OUT)/dataset --cvae $(PAPER_OUT)/models/cvae \
		--score $(PAPER_OUT)/models/score --out $(PAPER_OUT)/models/labels_mined
	for e in sanity ladder; do \
	  $(BIN)/pregrasp eval run --experiment $$e --profile paper --models $(PAPER_OUT)/models --dataset $(PAPER_OUT)/dataset \
	    --seeds $(STATE_SEEDS) --out $(PAPER_OUT)/state_runs || exit 1; \
	done
	$(BIN)/pregrasp plan-labels --profile paper --runs $(PAPER_OUT)/state_runs/sanity $(PAPER_OUT)/state_runs/ladder \
		--models $(PAPER_OUT)/models --dataset $(PAPER_OUT)/dataset --out $(PAPER_OUT)/models/labels_states
	@mkdir -p $(PAPER_OUT)/models_states
	for d in cvae pretrain labels labels_mined labels_states; do ln -sfn ../models/$$d $(PAPER_OUT)/models_states/$$d; done
	$(BIN)/pregrasp train score --profile paper --labels $(PAPER_OUT)/models_states/labels \
		$(PAPER_OUT)/models_states/labels_mined $(PAPER_OUT)/models_states/labels_states \
		--pretrain $(PAPER_OUT)/models_states/pretrain --for-mining --out $(PAPER_OUT)/models_states/score

# Labels along a push (manifests/label_poses/ladder_slides.yaml: the ladder scenes' objects slid
# over the table edge, with the grasps the seed search certifies there) and the score fitted on
# all four label sets into $(PAPER_OUT)/models_poses. About 12 min on 2 cores; resumable. The
# ladder's pregrasps need it together with plan.final_placement and plan.mppi.drag_m (README:
# Planning); on the sanity scenes it measured worse than models_states.
poses-round: assets
	$(BIN)/pregrasp plan-labels --profile paper --poses-from ladder_slides --certified 3 \
		--models $(PAPER_OUT)/models --dataset $(PAPER_OUT)/dataset --out $(PAPER_OUT)/models/labels_poses
	@mkdir -p $(PAPER_OUT)/models_poses
	for d in cvae pretrain labels labels_mined labels_states labels_poses; do ln -sfn ../models/$$d $(PAPER_OUT)/models_poses/$$d; done
	$(BIN)/pregrasp train score --profile paper --labels $(PAPER_OUT)/models_poses/labels \
		$(PAPER_OUT)/models_poses/labels_mined $(PAPER_OUT)/models_poses/labels_states \
		$(PAPER_OUT)/models_poses/labels_poses --pretrain $(PAPER_OUT)/models_poses/pretrain --for-mining \
		--out $(PAPER_OUT)/models_poses/score

# The paper profile's experiments (params.yaml eval.experiments: main, scale, ablation, ik_order,
# baseline; 3 seeds, 10 paths), resumable: an interrupted run loses no finished plan run. MODELS and
# DATASET must be paper-profile outputs (the defaults are data/, which `make demo` fills with the
# smoke profile's); one row: pregrasp eval run --experiment scale --row 0.5x1x1 ...
MODELS          ?= data/train
DATASET         ?= data/datagen
EXPERIMENTS_OUT ?= data/experiments-paper
tables: assets
	$(BIN)/pregrasp eval run --params params.yaml --profile paper --models $(MODELS) --dataset $(DATASET) \
		--out $(EXPERIMENTS_OUT)
	$(BIN)/pregrasp eval tables --experiments-dir $(EXPERIMENTS_OUT) --out $(EXPERIMENTS_OUT)/report

# Add an object: put manifests/objects/<id>.yaml in place and list <id> under the profile's
# datagen.objects (or use 'objects: all'). DVC reruns what depends on it; datagen and the score
# labels compute only the new cells (the others are current and resumed), the models retrain.
retrain: assets
	@test -d .dvc || $(BIN)/dvc init -q --no-scm
	@$(BIN)/python -c 'import json,pathlib; p=pathlib.Path("data/train/score/metrics.json"); p.exists() and pathlib.Path("data/train/score/metrics.previous.json").write_text(p.read_text())'
	PATH="$(CURDIR)/$(BIN):$$PATH" $(BIN)/dvc repro train_score train_cvae
	@$(BIN)/python -m train.compare_metrics data/train/score/metrics.previous.json data/train/score/metrics.json

test: assets
	$(BIN)/pytest -q

test-slow: assets
	$(BIN)/pytest -q -m slow

bench: assets
	$(BIN)/pregrasp bench fk
	$(BIN)/pregrasp bench wrench
	$(BIN)/pregrasp bench datagen
	$(BIN)/pregrasp bench objects
	$(BIN)/pregrasp bench plan

clean:
	rm -rf data bench .pytest_cache
