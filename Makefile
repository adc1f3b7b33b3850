# Both targets build the virtual environment from nothing (pinned by requirements.lock).
PYTHON ?= python3.12
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.fwbc-installed
export MUJOCO_GL ?= egl

.PHONY: demo test lint bench clean

$(STAMP): pyproject.toml requirements.lock plugins/lerobot_policy_pi05_force/pyproject.toml plugins/lerobot_env_fwbc/pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -r requirements.lock
	$(BIN)/pip install --quiet --no-deps -e . -e plugins/lerobot_policy_pi05_force -e plugins/lerobot_env_fwbc
	# openpi's websocket client: its wheel pins numpy<2, its code runs on LeRobot's numpy 2 (docs/serving.md)
	$(BIN)/pip install --quiet --no-deps openpi-client==0.1.2
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/fwbc demo --out fwbc_out

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/pytest

bench: $(STAMP)
	$(BIN)/python benchmarks/sim_speed.py

clean:
	rm -rf $(VENV) fwbc_out
