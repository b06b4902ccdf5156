# Two commands for a new user: `make run` (the main job) and `make test` (the whole suite).
# Both set up .venv first: the Debian packages the speech engine needs, then the project and its tools.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
APT_PACKAGES := espeak-ng libespeak-ng1 graphviz chromium
OUT ?= out
MODULE_DIRS := config app behaviors skills hardware face lab

.PHONY: run test lint typecheck setup system-packages bench wheel-check clean

# --overwrite: `make run` again replaces the last run's log and WAVs (a bare `nicol-app run` never does).
run: setup
	$(BIN)/nicol-app run scenarios/handover.yaml --log $(OUT)/handover.jsonl --out-dir $(OUT)/handover \
		--snapshot $(OUT)/handover.png --overwrite

test: setup lint typecheck
	$(BIN)/pytest

setup: system-packages $(STAMP)

# espeak-ng is what pyttsx3 drives on Linux, graphviz draws trees (`nicol-app show`), chromium is the browser the
# console's tests drive; installed when missing (root on the target machines, sudo elsewhere).
system-packages:
	@if ! command -v espeak-ng >/dev/null 2>&1 || ! command -v dot >/dev/null 2>&1 || ! command -v chromium >/dev/null 2>&1; then \
		SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
		$$SUDO apt-get update -qq && \
		DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq --no-install-recommends $(APT_PACKAGES) >/dev/null; \
	fi

$(STAMP): pyproject.toml
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "make: $(PYTHON) is required"; exit 2; }
	[ -x $(BIN)/python ] || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[dev]'
	touch $(STAMP)

lint: setup
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

# mypy sees the folders under their installed names through a tree of links.
typecheck: setup
	@mkdir -p .typecheck/nicol
	@for d in $(MODULE_DIRS); do ln -sfn ../../$$d .typecheck/nicol/$$d; done
	$(BIN)/mypy

bench: setup
	$(BIN)/nicol-app bench sim

# A built wheel must import as well as the editable install.
wheel-check: setup
	rm -rf build/wheel-check && $(BIN)/python -m build -q --wheel --outdir build/wheel-check .
	$(PYTHON) -m venv build/wheel-check/venv
	build/wheel-check/venv/bin/pip install -q build/wheel-check/*.whl
	cd build && wheel-check/venv/bin/python -c "import nicol.config, nicol.app, nicol.hardware, nicol.face, nicol.skills, nicol.behaviors, nicol.lab; print('wheel imports')"

clean:
	rm -rf $(VENV) build .typecheck .mypy_cache .pytest_cache .ruff_cache $(OUT)
