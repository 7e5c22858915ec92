# `make demo`: set up and run the bundled demo protocol.
# `make test`: set up, lint (ruff, mypy) and run the test suite (on every core: pytest-xdist, see pyproject.toml).
VENV ?= .venv
# The suite writes bytecode even where PYTHONDONTWRITEBYTECODE is set (as on the shared machines
# this project is developed on): without it every pytest process compiles study/ again and
# rewrites every test module's asserts again, about 6 s of CPU of each worker's 15 s of
# collection (issue 24). The files go to the __pycache__ folders .gitignore names; a folder of
# their own (PYTHONPYCACHEPREFIX) would stop Python reading the venv's own __pycache__ and
# compile all of it again (98 MB here; a first collection of 61 s against 17 s).
PYTEST = env -u PYTHONDONTWRITEBYTECODE $(VENV)/bin/python -m pytest
# One worker more than the cores: a quarter of the suite's time is spent waiting (ffmpeg, Chromium,
# PostgreSQL, NAOqi over qi, rendering subprocesses), which a third worker fills on two cores
# (issue 24: 356 s with two workers, 287 s with three, quiet, 2 cores).
WORKERS ?= $(shell echo $$(( $$(nproc) + 1 )))

.PHONY: setup demo lint test test-slow bench clean

setup:
	@bash scripts/setup.sh

demo: setup
	$(VENV)/bin/study run protocols/demo.yaml

lint: setup
	$(VENV)/bin/ruff check study tests benchmarks
	$(VENV)/bin/ruff format --check study tests benchmarks
	$(VENV)/bin/mypy

test: lint
	$(PYTEST) -q -n $(WORKERS)

test-slow: setup
	$(PYTEST) -q -m slow

bench: setup
	@for b in benchmarks/*.py; do echo "== $$b"; $(VENV)/bin/python $$b || exit 1; done

clean:
	rm -rf runs reports/*/
