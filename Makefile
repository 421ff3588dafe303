# Two commands do all set-up on a fresh machine: `make run` and `make test`.
# Both create (or reuse) .venv from requirements.txt (runtime pins) and requirements-test.txt
# (test-only pins), install the package editable, build nav2_msgs (FollowPath, SpeedLimit)
# into .venv unless a ROS install provides it (interfaces/build_nav2_msgs.py: a few seconds once,
# skipped when up to date; without gcc/g++ it says so in one line and the action is off),
# and check that the pins satisfy setup.py.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

# `make test`: ruff, then the whole suite on both cores (pytest-xdist; the timing-sensitive
# graph files in one serial group, see test/conftest.py), under 8 minutes on a 2-core machine.
# `make check`: ruff and the unit tests (no ROS graph) but the slow offline ones (marker `full`:
# installs, whole reproductions, Dask clusters; make test runs them), the edit loop.
JOBS   ?= 2
XDIST  := -n $(JOBS) --dist loadgroup

.PHONY: run test check lint bench soak clean

NAV2_MSGS := interfaces/build_nav2_msgs.py interfaces/nav2_msgs_codegen.py $(wildcard interfaces/nav2_msgs/*/*)

$(STAMP): requirements.txt requirements-test.txt setup.py setup.cfg pyproject.toml package.xml $(NAV2_MSGS)
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade "pip>=23" "setuptools>=65,<80" wheel
	$(BIN)/python -m pip install -q -r requirements.txt -r requirements-test.txt
	$(BIN)/python -m pip install -q --no-deps --no-build-isolation -e .
	$(BIN)/python interfaces/build_nav2_msgs.py
	$(BIN)/python -m pip check
	# numba's cache of the default simulation (issue 25: a user's first `diffbot simulate`
	# loads its loops instead of compiling them; keyed by the editable install's paths)
	$(BIN)/diffbot simulate --no-figures --duration 0.01 --out $(VENV)/.warmup > /dev/null
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/bringup --config config/paper_circle.yaml

lint: $(STAMP)
	$(BIN)/ruff check .

# the suite in two passes (diffbot_interception/testing/passes.py): everything but the
# timing-sensitive graph files (test/conftest.py SERIAL) on $(JOBS) workers, and those files one
# after another.  PASSES=one-after-another (the default): the serial files alone after the rest
# (under a second worker's load their periods, latencies and stop times failed).
# PASSES=together: both at once, the rest at nice 10 on the CPU the serial pass leaves; not
# yet the default: no quiet machine here to show that the serial files pass beside it (README)
PASSES ?= one-after-another
test: lint
	$(BIN)/python -m diffbot_interception.testing.passes --jobs $(JOBS) --passes $(PASSES)

check: lint
	$(BIN)/python -m pytest -q $(XDIST) --durations=10 -m 'not full' test/unit

bench: $(STAMP)
	$(BIN)/python benchmarks/run_all.py

# `make soak`: the lockstep soak (benchmarks/soak.py), then a standing session of SOAK_MINUTES
# wall minutes under a stand-in navigator (benchmarks/soak_standing.py, issue 21 item 8)
SOAK_MINUTES ?= 60
soak: $(STAMP)
	$(BIN)/python benchmarks/soak.py
	$(BIN)/python benchmarks/soak_standing.py --minutes $(SOAK_MINUTES)

clean:
	rm -rf $(VENV) runs bench.json build *.egg-info
