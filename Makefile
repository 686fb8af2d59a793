# Two commands do all the set-up on a fresh machine:
#   make demo   - create .venv, install hydrotwin, run the main job on the embedded default
#   make test   - create .venv, install hydrotwin with test extras, run the whole suite
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
export MUJOCO_GL ?= egl
# small dense algebra on 2 cores shared with MuJoCo: threaded BLAS only oversubscribes
export OMP_NUM_THREADS ?= 1

$(BIN)/activate:
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip

$(VENV)/.installed: $(BIN)/activate pyproject.toml
	$(BIN)/pip install -q -e ".[dev]"
	touch $@

install: $(VENV)/.installed

demo: install
	$(BIN)/hydrotwin demo --out report

test: install
	$(BIN)/python -m pytest -q

.PHONY: install demo test
