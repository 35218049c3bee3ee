# Setup and main jobs. `make bench` and `make test` create .venv on first use.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: setup bench rollout test lint speed clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	# torch first, pinned to the CPU wheel on local disk: any other request pulls a multi-GB CUDA build.
	$(BIN)/pip install -q torch==2.13.0
	$(BIN)/pip install -q -e '.[dev,rl,plot,real]'
	touch $(STAMP)

setup: $(STAMP)

# The main job: a short simulated standing rollout (later: the benchmark).
bench: $(STAMP)
	$(BIN)/hexapod-gym stand --seconds 3

rollout: bench

test: $(STAMP)
	$(BIN)/python -m pytest -q tests

lint: $(STAMP)
	$(BIN)/ruff check hexapod_gym tests

speed: $(STAMP)
	$(BIN)/python -m hexapod_gym.tools.speed

clean:
	rm -rf $(VENV) build *.egg-info
