# The two commands: `make demo` (the main job) and `make test` (all tests).
# Both run `make setup` first, which does nothing when nothing changed.
SHELL := /bin/bash
RUN := scripts/run.sh
PYTEST_ARGS ?=

.PHONY: setup test demo bench bench-deps lock clean

setup:
	@bash scripts/setup.sh

test: setup
	@$(RUN) python -m pytest test $(PYTEST_ARGS)

demo: setup
	@$(RUN) python -m hlrf_bringup.demo $(DEMO_ARGS)

bench: setup bench-deps
	@$(RUN) python bench/run_all.py $(BENCH)

# Benchmark-only peers (Open3D, pyransac3d) into .venv/bench, constrained by the lock so that
# nothing in the project venv changes; skipped when requirements-bench.txt is unchanged.
BENCH_PREFIX := .venv/bench
bench-deps: setup
	@cmp -s requirements-bench.txt $(BENCH_PREFIX)/requirements-bench.txt || { \
	  $(RUN) python -m pip install --quiet --disable-pip-version-check --prefix $(BENCH_PREFIX) \
	    -c requirements.lock -r requirements-bench.txt && cp requirements-bench.txt $(BENCH_PREFIX)/; }

# Regenerate requirements.lock from requirements.in in a throwaway venv.
lock:
	@bash scripts/lock.sh

clean:
	rm -rf build install log
