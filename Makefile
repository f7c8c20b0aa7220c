# Convenience targets; CI runs `bash .ci/run`, which does all of this in a fresh venv.
VENV   ?= .venv
PY     := $(VENV)/bin/python

.PHONY: ci venv dev test test-thorough lint rust-check plugin-zip fuzz fuzz-cargo

ci:
	bash .ci/run

venv:
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install --quiet "maturin>=1.7,<2" ruff

# Build the extension in release mode and install it (with the test extras) into the venv.
dev: venv
	$(PY) -m pip install --quiet ".[test]"

# -P keeps the source tree off sys.path, so the installed package (with _core) is tested.
test:
	$(PY) -P -m pytest tests -ra

test-thorough:
	HYPOTHESIS_PROFILE=thorough $(PY) -P -m pytest tests -ra

lint:
	$(VENV)/bin/ruff check tests tin_refine
	cargo fmt --all -- --check
	cargo clippy --workspace --all-targets -- -D warnings

rust-check:
	cargo test --workspace

# The engine's fuzz campaign (tests/fuzz_families.py through every method, each call in a
# worker with a time limit); CI runs the same families briefly under hypothesis.
FUZZ_SECONDS ?= 1800
fuzz:
	$(PY) -P benchmarks/fuzz_campaign.py --seconds $(FUZZ_SECONDS)

# Coverage-guided fuzzing with libFuzzer. cargo-fuzz needs nightly features; RUSTC_BOOTSTRAP
# lets the stable toolchain provide them (`cargo install cargo-fuzz` first).
fuzz-cargo:
	cd crates/engine && RUSTC_BOOTSTRAP=1 cargo fuzz run conforming -- \
		-max_total_time=$(FUZZ_SECONDS) -max_len=400 -timeout=10 -rss_limit_mb=4096

# The QGIS plugin as the zip "Install from ZIP" accepts (tin_refine_qgis/ at its root).
plugin-zip:
	python3 scripts/plugin_zip.py --output dist/tin_refine_qgis.zip
