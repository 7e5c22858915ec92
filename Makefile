# `make demo`: set up and run the bundled demo protocol.
# `make test`: set up and run the test suite.
VENV ?= .venv

.PHONY: setup demo test test-slow bench clean

setup:
	@bash scripts/setup.sh

demo: setup
	$(VENV)/bin/study run protocols/demo.yaml

test: setup
	$(VENV)/bin/python -m pytest -q

test-slow: setup
	$(VENV)/bin/python -m pytest -q -m slow

bench: setup
	@for b in benchmarks/*.py; do echo "== $$b"; $(VENV)/bin/python $$b || exit 1; done

clean:
	rm -rf runs reports/*/
