# Two commands on a fresh machine: `make run` trains the paper's main job, `make test` runs the tests.
PYTHON ?= python3.11
VENV   := .venv
PY     := $(VENV)/bin/python

.PHONY: install run test bench bench-envs bench-agents bench-train table sweep

install: $(VENV)/.installed

$(VENV)/.installed: requirements.txt
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install -q -r requirements.txt
	touch $@

$(VENV)/.installed-ray: $(VENV)/.installed requirements-ray.txt   # optional extra: the grid on a Ray cluster
	$(VENV)/bin/pip install -q -r requirements-ray.txt
	touch $@

run: install            ## the paper's main job: ball-run, GSRL-5, 3000 episodes
	$(PY) gspd.py --env ball-run --N 5

test: $(VENV)/.installed-ray   # with the Ray extra, so the Ray test runs too
	$(PY) -m pytest -q tests

bench: bench-envs bench-agents bench-train

bench-envs: install
	$(PY) bench/envs.py

bench-agents: install
	$(PY) bench/agents.py

bench-train: install
	$(PY) bench/train.py

sweep: install          ## the N sweep on ball-run, 3 seeds
	$(PY) gspd.py sweep --env ball-run --Ns 0,1,2,5,10,50,T --seeds 0,1,2

table: install          ## Table 1 + Figures 2-3 on all six tasks (seed 0), then ball-run over 3 seeds
	$(PY) gspd.py table --seeds 0
	$(PY) gspd.py table --envs ball-run --seeds 0,1,2 --results results/ball-run-3-seeds
