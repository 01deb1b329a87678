# Two commands do all the set-up on a fresh clone: `make demo` and `make test`.
PYTHON ?= python3
# one BLAS thread: on two shared cores threaded BLAS made small products 50x slower
export OPENBLAS_NUM_THREADS = 1
export OMP_NUM_THREADS = 1
export MUJOCO_GL = egl
comma := ,
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# exact versions with hashes, what the suite was run with; `make lock` refreshes it from pyproject's ranges
LOCK := requirements.lock
EXTRAS := test,dev,ray

.PHONY: demo test fuzz install lint bench clean lock test-latest

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip

$(STAMP): $(PY) pyproject.toml $(LOCK)
	$(PY) -m pip install --quiet --require-hashes -r $(LOCK)
	$(PY) -m pip install --quiet --no-deps -e .
	touch $(STAMP)

lock: $(PY)
	$(PY) -m pip install --quiet uv
	$(VENV)/bin/uv pip compile pyproject.toml $(addprefix --extra ,$(subst $(comma), ,$(EXTRAS))) \
		--universal --python-version 3.11 --generate-hashes --upgrade --quiet -o $(LOCK)

# the suite on the newest versions pyproject's ranges allow (a break upstream shows here first)
test-latest:
	$(PYTHON) -m venv .venv-latest
	.venv-latest/bin/python -m pip install --quiet --upgrade pip
	.venv-latest/bin/python -m pip install --quiet --upgrade -e ".[$(EXTRAS)]"
	.venv-latest/bin/python -m pytest -q

install: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/workbench demo --out results/demo

test: $(STAMP)
	$(PY) -m pytest -q

# thousands of seeded fuzz cases per backend (make test runs 150); failing solves saved in results/fuzz
fuzz: $(STAMP)
	FUZZ_CASES=$${FUZZ_CASES:-2000} FUZZ_OUT=results/fuzz $(PY) -m pytest -q -s tests/test_fuzz_formulations.py

# no formatter runs, so no formatter markers either
lint: $(STAMP)
	$(VENV)/bin/ruff check .
	! grep -rn --include=*.py "fmt: \(skip\|off\|on\)" workbench robots formulations solvers sims tests bench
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

# Drake's solvers on our QP (drake 1.51.1; its pydrake is imported by our python)
.PHONY: bench-peers-drake
DRAKE := .venv-drake
$(DRAKE)/bin/python:
	$(PYTHON) -m venv $(DRAKE)
	$(DRAKE)/bin/pip install --quiet drake==1.51.1

bench-peers-drake: $(STAMP) $(PEERS)/bin/python $(DRAKE)/bin/python
	$(PY) bench/peers/run.py --tsid-python $(PEERS)/bin/python --drake-python $(DRAKE)/bin/python

bench: $(STAMP)
	for b in bench/*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

clean:
	rm -rf $(VENV) .venv-latest $(PEERS) $(DRAKE) .pytest_cache results
