# The two commands of the README: `make run` (the main job) and `make test`.
# Both install missing system packages first (scripts/setup.sh, idempotent).

CARGO ?= cargo

.PHONY: setup run test lint bench clean

setup:
	@bash scripts/setup.sh

## The main job: the workbench once it exists; for now detection on the bundled sample pair.
run: setup
	$(CARGO) run --quiet -- demo

## Everything CI checks: formatting, lints, and the whole test suite.
test: setup lint
	$(CARGO) test --all-targets

lint:
	$(CARGO) fmt --all -- --check
	$(CARGO) clippy --all-targets -- -D warnings

bench: setup
	$(CARGO) bench --bench pipeline

clean:
	$(CARGO) clean
