# One test command for everything: `make test` = the Rust workspace tests, then the Python tests
# of the plugin against a freshly built wheel in a virtual environment under the target dir.
#
#   make test          cargo test --workspace --locked, then test-python
#   make test-rust     cargo test --workspace --locked
#   make test-python   venv + maturin wheel (dev profile) + pytest -ra plugin/tests
#   make wheel         the release wheel into $(WHEEL_DIR)
#   make bench-python  bench/python_overhead (release wheel, 1,000,000 poses)
#
# Variables: CARGO_TARGET_DIR (respected; default ./target), PYTHON (the interpreter the venv is
# made from; default python3), PYTEST_ARGS (extra pytest arguments).

SHELL := /bin/bash
.SHELLFLAGS := -eu -o pipefail -c

PYTHON ?= python3
TARGET_DIR := $(if $(CARGO_TARGET_DIR),$(CARGO_TARGET_DIR),$(CURDIR)/target)
VENV := $(TARGET_DIR)/python-venv
VENV_PY := $(VENV)/bin/python
WHEEL_DIR := $(TARGET_DIR)/wheels
# The test dependencies (see plugin/pyproject.toml [project.optional-dependencies] test).
PY_TEST_DEPS := maturin numpy pytest robodk "dask[distributed]" pandas
PYTEST_ARGS ?=

.PHONY: test test-rust test-python venv wheel-dev wheel bench-python

test: test-rust test-python

test-rust:
	cargo test --workspace --locked

$(VENV_PY):
	$(PYTHON) -m venv "$(VENV)"

# Stamp: reinstall the dependencies only when this list changes.
$(VENV)/.deps: Makefile | $(VENV_PY)
	"$(VENV_PY)" -m pip install --quiet --upgrade pip
	"$(VENV_PY)" -m pip install --quiet $(PY_TEST_DEPS)
	touch "$@"

venv: $(VENV)/.deps

# The wheel of the working tree (dev profile: fast to build, enough for the tests), installed
# over whatever version the venv had.
wheel-dev: venv
	rm -rf "$(WHEEL_DIR)/dev"
	"$(VENV)/bin/maturin" build --quiet --strip --profile dev --manifest-path plugin/Cargo.toml --interpreter "$(VENV_PY)" --out "$(WHEEL_DIR)/dev"
	"$(VENV_PY)" -m pip install --quiet --force-reinstall --no-deps "$(WHEEL_DIR)"/dev/robomach-*.whl

# pytest's exit code 5 ("no tests collected") is a failure too.
test-python: wheel-dev
	rc=0; (cd plugin && "$(VENV_PY)" -m pytest -ra $(PYTEST_ARGS) tests) || rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "error: pytest collected no tests" >&2; exit 1; fi; exit $$rc

wheel: venv
	"$(VENV)/bin/maturin" build --release --strip --manifest-path plugin/Cargo.toml --interpreter "$(VENV_PY)" --out "$(WHEEL_DIR)/release"

bench-python: wheel
	"$(VENV_PY)" -m pip install --quiet --force-reinstall --no-deps "$(WHEEL_DIR)"/release/robomach-*.whl
	"$(VENV_PY)" bench/python_overhead/fk_jacobian.py
