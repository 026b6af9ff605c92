# Two commands on a fresh machine: `make run` trains the paper's main job, `make test` runs the tests.
PYTHON ?= python3.11
VENV   := .venv
PY     := $(VENV)/bin/python
# PyPI bullet-safety-gym, the speed reference of bench-envs, gets a venv of its own: it pins an older gymnasium
REF    := .venv-ref

.PHONY: install run test test-ray bench bench-envs bench-agents bench-train bench-kernels table frontier sweep docs pictures

install: $(VENV)/.installed

$(VENV)/.installed: requirements.txt
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install -q -r requirements.txt
	touch $@

$(REF)/.installed: requirements-ref.txt
	$(PYTHON) -m venv $(REF)
	$(REF)/bin/pip install -q -r requirements-ref.txt
	touch $@

$(VENV)/.installed-ray: $(VENV)/.installed requirements-ray.txt   # optional extra: the grid on a Ray cluster
	$(VENV)/bin/pip install -q -r requirements-ray.txt
	touch $@

run: install            ## the paper's main job: ball-run, GSRL-5, 3000 episodes
	$(PY) gspd.py --env ball-run --N 5

test: install           ## the suite on both cores; a file of tests that share a fixture stays in one worker
	$(PY) -m pytest -q -n 2 --dist loadgroup --ignore tests/test_ray.py tests

test-ray: $(VENV)/.installed-ray   ## the optional Ray extra and its test: one tiny grid run on a local Ray instance
	$(PY) -m pytest -q tests/test_ray.py   # most of its ~15 s is Ray starting its processes; CI runs it after make test

bench: bench-envs bench-agents bench-train bench-kernels

bench-envs: install $(REF)/.installed
	GSPD_REF_PYTHON=$(REF)/bin/python $(PY) bench/envs.py

bench-agents: install
	$(PY) bench/agents.py

bench-train: install
	$(PY) bench/train.py

bench-kernels: install   ## do pinned kernels give the reference machine's rows here, and at what cost
	$(PY) bench/kernels.py

# The grids train only the runs without a record in results/records/ and draw from the records: stop them
# at will, re-run them (on any machine, from the committed records) to continue.
sweep: install          ## the N sweep on ball-run, 3 seeds
	$(PY) experiments.py sweep --env ball-run --Ns 0,1,2,5,10,50,T --seeds 0,1,2

table: install          ## Table 1 + Figures 2-3: the paper's five settings and GSRL-5 with the PID on all six tasks, seeds 0-2 (108 runs)
	$(PY) experiments.py table --seeds 0,1,2

frontier: install       ## return against safety on ball-run, ball-circle and car-reach as each constraint is tightened, seeds 0-2
	$(PY) experiments.py frontier --env ball-run --seeds 0,1,2
	$(PY) experiments.py frontier --env ball-circle --seeds 0,1,2
	$(PY) experiments.py frontier --env car-reach --seeds 0,1,2   # its budgets follow its cost scale (experiments.BUDGETS)

docs: install           ## remake the generated blocks of README.md, results/README.md and docs/*.md (Table 1, frontiers, the study's rows, the grid's compute) from their records
	$(PY) generated.py README.md results/README.md docs/*.md

# The README's GIFs: seed 0 of each setting, trained for the paper's 3000 episodes into runs/ unless there
# already (an interrupted run resumes), then the first episode of a 200-episode eval, filmed. The runs are
# the plain CLI's, so `make run`'s run (ball-run, N 5) is used here too.
PICTURES := results/ball-run-unconstrained.gif results/ball-run-N5.gif \
            results/car-circle-unconstrained.gif results/car-circle-N5.gif
TRAIN = if [ -f $(@D)/checkpoint.pt ]; then $(PY) gspd.py --resume $(@D); \
        else $(PY) gspd.py --no-live $(1); fi

pictures: $(PICTURES)   ## make -j2 pictures trains two runs at a time

results/%.gif: runs/%-ppo-s0/summary.json
	$(PY) gspd.py eval runs/$*-ppo-s0 --gif $@

runs/ball-run-unconstrained-ppo-s0/summary.json:   | $(VENV)/.installed ; $(call TRAIN,--env ball-run --unconstrained)
runs/ball-run-N5-ppo-s0/summary.json:              | $(VENV)/.installed ; $(call TRAIN,--env ball-run --N 5)
runs/car-circle-unconstrained-ppo-s0/summary.json: | $(VENV)/.installed ; $(call TRAIN,--env car-circle --unconstrained)
runs/car-circle-N5-ppo-s0/summary.json:            | $(VENV)/.installed ; $(call TRAIN,--env car-circle --N 5)
