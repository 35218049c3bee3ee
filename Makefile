# Setup and main jobs. `make bench` and `make test` create .venv on first use.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: setup setup-cluster bench report train evaluate stand test lint speed clean

$(STAMP): pyproject.toml setup.py
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	# torch first, pinned to the CPU wheel on local disk: any other request pulls a multi-GB CUDA build.
	$(BIN)/pip install -q torch==2.13.0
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

# Train the residual policy from scratch (train/ppo.yml; ~1 h on 2 cores) and evaluate the
# shipped one against the classical controller.
train: $(STAMP)
	$(BIN)/python train/train.py --algo ppo --seed 0

evaluate: $(STAMP)
	$(BIN)/hexapod-gym evaluate --policies $(SHIPPED)

stand: $(STAMP)
	$(BIN)/hexapod-gym stand --seconds 3

# The whole suite, Ray included (the cluster extra is installed for it).
test: $(VENV)/.cluster
	$(BIN)/python -m pytest -q tests

lint: $(STAMP)
	$(BIN)/ruff check hexapod_gym tests

speed: $(STAMP)
	$(BIN)/python -m hexapod_gym.perf.sim_speed

clean:
	rm -rf $(VENV) build dist *.egg-info
