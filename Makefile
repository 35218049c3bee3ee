# Setup and main jobs. `make bench` and `make test` create .venv on first use.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
TORCH  := 2.13.0
TORCH_CPU_INDEX := https://download.pytorch.org/whl/cpu

.PHONY: setup setup-cluster setup-gpu test-long test-all bench report train evaluate evaluate-transfer stand test lint speed clean

$(STAMP): pyproject.toml setup.py
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	# torch first, a CPU build (PyPI's Linux torch is the multi-GB CUDA build): from PyTorch's CPU
	# index (the +cpu pin keeps pip from taking PyPI's build through other configured indexes);
	# where that index is out of reach (short timeout, no retries), the pinned torch==2.13.0 from
	# the configured indexes: on this project's machines the CPU wheel on local disk.
	$(BIN)/pip install -q --timeout 5 --retries 0 --index-url $(TORCH_CPU_INDEX) 'torch==$(TORCH)+cpu' \
		|| $(BIN)/pip install -q torch==$(TORCH)
	$(BIN)/pip install -q -e '.[dev,rl,plot,real,video,zoo,mujoco,tune]'
	touch $(STAMP)

setup: $(STAMP)

# Ray, for `hexapod-gym benchmark --ray-address` (the cluster extra); not part of `make setup`.
setup-cluster: $(VENV)/.cluster
$(VENV)/.cluster: $(STAMP)
	$(BIN)/pip install -q -e '.[cluster]'
	touch $@

# The main job: the quick benchmark - uncompensated vs classical (vs the shipped residual
# policy, when baselines/ has it) on the dissertation's experiments, report in results/.
SHIPPED  := $(notdir $(patsubst %/model.zip,%,$(wildcard baselines/*/model.zip)))
POLICIES ?= uncompensated classical $(SHIPPED)
bench: $(STAMP)
	$(BIN)/hexapod-gym benchmark --suite quick --policies $(POLICIES)

# The dissertation reproduction report (every scenario, sim vs dissertation; minutes).
report: $(STAMP)
	$(BIN)/python -m hexapod_gym.scenarios.report

# Train the shipped residual's recipe from scratch, one run per seed in SEEDS, all at once:
# make train SEEDS="0 1 2". TRAIN_CONFIG: the batched layout of issue 28 by default (MuJoCo,
# 32 robots per step in 2 workers of 16, train/ppo_posture_tuned_mujoco.yml);
# TRAIN_CONFIG=train/ppo_posture_tuned.yml is the PyBullet recipe the shipped seeds ran (4 runs
# on 2 cores for 105 min each). Ship with python -m hexapod_gym.rl.ship.
SEEDS ?= 0
MINUTES ?= 105
TRAIN_CONFIG ?= train/ppo_posture_tuned_mujoco.yml
train: $(STAMP)
	mkdir -p runs/logs
	for s in $(SEEDS); do OMP_NUM_THREADS=1 $(BIN)/hexapod-gym train --config $(TRAIN_CONFIG) \
		--seed $$s --max-wall-minutes $(MINUTES) --out runs/$(notdir $(basename $(TRAIN_CONFIG)))_seed$$s \
		--no-progress > runs/logs/$(notdir $(basename $(TRAIN_CONFIG)))_seed$$s.log 2>&1 & done; wait

# The test report in docs/reports/evaluation/ (issue 16): the residual on the tuned gains (3 training
# seeds), the posture recipe on the dissertation's gains, the first shipped residual and the walking
# residual (3 seeds, issue 32), against the three classical references (about 30 min on 2 cores).
TUNED_SEEDS := baselines/ppo_residual_tuned/seeds/seed0,baselines/ppo_residual_tuned/seeds/seed1,baselines/ppo_residual_tuned/seeds/seed2
WALKING_SEEDS := baselines/ppo_residual_walking/seeds/seed0,baselines/ppo_residual_walking/seeds/seed1,baselines/ppo_residual_walking/seeds/seed2
EVAL_ARGS := --policies ppo_residual ppo_residual_posture --groups ppo_residual_tuned=$(TUNED_SEEDS) \
	ppo_residual_walking=$(WALKING_SEEDS) --reference classical classical_tuned classical_robust
evaluate: $(STAMP)
	$(BIN)/hexapod-gym evaluate $(EVAL_ARGS) --out docs/reports/evaluation

# Transfer: the same policies on 15 test fields in MuJoCo (issue 17): the other engine for those
# trained in PyBullet; ppo_residual_walking trained in MuJoCo, so its transfer is make evaluate's PyBullet.
evaluate-transfer: $(STAMP)
	$(BIN)/hexapod-gym evaluate $(EVAL_ARGS) --backend mujoco --terrain-seeds 20000-20014 \
		--no-table-e1 --no-regressions --randomized-plants 0 --out docs/reports/evaluation_mujoco

stand: $(STAMP)
	$(BIN)/hexapod-gym stand --seconds 3

# Warp and MuJoCo Warp on the CPU, for the GPU-path smoke test (tests/perf/test_gpu_mapping.py;
# the gpu extra, ~150 MB download); not part of `make setup`.
setup-gpu: $(VENV)/.gpu
$(VENV)/.gpu: $(STAMP)
	$(BIN)/pip install -q -e '.[gpu]'
	touch $@

# The fast part of the suite (minutes), Ray and the GPU-path smoke test included (their extras
# are installed for it); test-long: the long and real-time tests (tests/long_tests.txt);
# test-all: both. .ci/run runs both parts. pytest's exit code 5 (no test ran) fails either.
test: $(VENV)/.cluster $(VENV)/.gpu
	$(BIN)/python -m pytest -q tests -m "not long"

test-long: $(VENV)/.cluster $(VENV)/.gpu
	$(BIN)/python -m pytest -q tests -m long

test-all: test test-long

lint: $(STAMP)
	$(BIN)/ruff check hexapod_gym tests scripts studies

speed: $(STAMP)
	$(BIN)/python -m hexapod_gym.perf.sim_speed

clean:
	rm -rf $(VENV) build dist *.egg-info
