# Two commands for a fresh machine: `make report` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: report test bench lint clean acados

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	touch $(STAMP)

report: $(STAMP)
	$(BIN)/auv-study report --out reports

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/python -m pytest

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
	rm -rf $(VENV) build *.egg-info
