# Two commands do all the set-up on a fresh clone: `make demo` and `make test`.
PYTHON ?= python3
# one BLAS thread: on two shared cores threaded BLAS made small products 50x slower
export OPENBLAS_NUM_THREADS = 1
export OMP_NUM_THREADS = 1
export MUJOCO_GL = egl
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test fuzz install lint bench clean

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip

$(STAMP): $(PY) pyproject.toml
	$(PY) -m pip install --quiet -e ".[test,dev,ray]"
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/workbench demo

test: $(STAMP)
	$(PY) -m pytest -q

# thousands of seeded fuzz cases per backend (make test runs 150); failing solves saved in results/fuzz
fuzz: $(STAMP)
	FUZZ_CASES=$${FUZZ_CASES:-2000} FUZZ_OUT=results/fuzz $(PY) -m pytest -q -s tests/test_fuzz_formulations.py

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/mypy workbench robots formulations solvers sims

bench: $(STAMP)
	for b in bench/*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

clean:
	rm -rf $(VENV) .pytest_cache results
