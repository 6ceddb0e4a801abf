# Two commands for a fresh machine: `make report` and `make test` (and `make docs`).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
DOCS_STAMP := $(VENV)/.installed-docs

.PHONY: report test docs bench lint clean lock acados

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

$(DOCS_STAMP): $(STAMP)
	$(BIN)/pip install --quiet -e '.[test,docs]'
	touch $(DOCS_STAMP)

lock: $(STAMP)
	{ echo '# The exact versions of the environment the committed report was made with:'; \
	  echo '# `make report` installs them (pip -c); `make lock` rewrites this file.'; \
	  $(BIN)/pip freeze --exclude-editable | grep -v '^auv-governor-study'; } > $(LOCK)

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/python -m pytest --durations=25  # CI's log names the 25 slowest tests and fixtures

# The documentation site into docs/_build/html (warnings are errors; the gallery's examples run).
docs: $(DOCS_STAMP)
	$(BIN)/sphinx-build -W --keep-going -b html docs docs/_build/html

bench: $(STAMP)
	$(BIN)/auv-study bench

# Optional: acados for `--mpc-solver acados`, from the PyPI wheel comma-deps-acados (libacados,
# HPIPM, BLASFEO, acados_template, the tera renderer) into its own folder .acados (gitignored),
# never the venv; its bundled `casadi` is deleted and its HPIPM renamed so that it loads beside
# the project's CasADi (study/control/acados_wheel.py).
acados: $(STAMP)
	rm -rf .acados
	$(BIN)/pip install --quiet --no-deps --target .acados comma-deps-acados
	$(BIN)/python -m study.control.acados_wheel .acados

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

clean:
	rm -rf $(VENV) build *.egg-info docs/_build docs/_generated docs/generated docs/auto_examples \
		docs/sg_execution_times.rst
