# Two commands do all the set-up on a fresh clone: `make demo` and `make test`.
PYTHON ?= python3
# one BLAS thread: on two shared cores threaded BLAS made small products 50x slower
export OPENBLAS_NUM_THREADS = 1
export OMP_NUM_THREADS = 1
export MUJOCO_GL = egl
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test install lint bench clean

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

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/mypy workbench robots formulations solvers sims

# TSID in its own venv (pin 3.4 imports only with urdfdom 4.0.1 and tinyxml2 10.0.0)
.PHONY: bench-peers
PEERS := .venv-peers
$(PEERS)/bin/python:
	$(PYTHON) -m venv $(PEERS)
	$(PEERS)/bin/pip install --quiet tsid==1.7.1 pin==3.4.0 example-robot-data==4.3.0 \
		eiquadprog==1.2.9 cmeel-urdfdom==4.0.1 cmeel-tinyxml2==10.0.0

bench-peers: $(STAMP) $(PEERS)/bin/python
	$(PY) bench/peers/run.py --tsid-python $(PEERS)/bin/python

bench: $(STAMP)
	for b in bench/*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

clean:
	rm -rf $(VENV) .pytest_cache results
