# Two commands for a fresh machine: `make report` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: report test bench lint clean lock

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	touch $(STAMP)

# The exact versions the committed report was made with (pip freeze of its environment):
# `make report` installs them; `make test` keeps pyproject.toml's lower bounds and takes
# the newest releases. Refresh with `make lock` after a dependency change.
LOCK := requirements-lock.txt
LOCKED := $(VENV)/.locked

$(LOCKED): $(STAMP) $(LOCK)
	$(BIN)/pip install --quiet -c $(LOCK) -e '.[test]'
	touch $(LOCKED)

report: $(LOCKED)
	$(BIN)/auv-study report --out reports

lock: $(STAMP)
	$(BIN)/pip freeze --exclude-editable | grep -v '^auv-governor-study' > $(LOCK)

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/python -m pytest

bench: $(STAMP)
	$(BIN)/auv-study bench

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

clean:
	rm -rf $(VENV) build *.egg-info
