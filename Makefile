# Two entry points for a newcomer (see README): `make demo` and `make test`.
# Both create ./.venv and install everything they need into it.
PYTHON ?= python3
VENV := .venv
STAMP := $(VENV)/.installed

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install --upgrade pip wheel setuptools
	$(VENV)/bin/pip install -e '.[test,ray]'
	touch $(STAMP)

.PHONY: install demo test
install: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/python experiments/demo.py

# Lint (pycodestyle, pyflakes, import order) and types (pyright, basic mode) first: both are seconds.
test: $(STAMP)
	$(VENV)/bin/ruff check ffjax experiments tests
	$(VENV)/bin/pyright -p pyproject.toml
	JAX_PLATFORMS=cpu $(VENV)/bin/python -m pytest -q -p no:cacheprovider tests
