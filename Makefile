# `make run`: install into .venv, simulate the paper's robot (preset table1) for 30 s and find its
# steady gait.
# `make test`: install with the test extras and run the Rust and Python test suites, all of them.
# `make test-fast`: the Python tests not marked `slow` (under a minute on 2 cores).
# `make lint`: install the pinned lint extras and run ruff, rustfmt, clippy, mypy and stubtest.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
SOURCES := pyproject.toml Cargo.toml $(shell find crates python -type f -not -path '*/__pycache__/*' 2>/dev/null)

.PHONY: run test test-fast lint bench bench-sweep clean

# The package goes in from the abi3 wheel that `make wheel` ships, built once here: pip's own
# build of "." would compile the extension again, for the Python of an isolated environment.
# Its requirements download and install while the extension compiles.
$(VENV)/.installed: $(SOURCES)
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(call install_extra,wheel)
	rm -f dist/ciliahop-*.whl
	$(call requirements,. test) > $(VENV)/requirements.txt
	$(BIN)/python -m pip install --quiet -r $(VENV)/requirements.txt & requirements=$$!; \
		$(BIN)/maturin build --release --out dist; built=$$?; \
		wait $$requirements && [ $$built -eq 0 ]
	wheel="$$(ls dist/ciliahop-*.whl)" && $(BIN)/python -m pip install --quiet --force-reinstall --no-deps "$$wheel" \
		&& $(BIN)/python -m pip install --quiet "$$wheel[test]"
	touch $@

run: $(VENV)/.installed
	$(BIN)/ciliahop simulate --preset table1 --duration 30 --output out/table1.parquet --plot out/table1.png
	$(BIN)/ciliahop gait --preset table1

# The Python suite on every core (pytest-xdist), a module's tests on one worker (they share
# module-scoped fixtures).
test: $(VENV)/.installed
	cargo test --profile release-tests -p ciliahop-core
	$(BIN)/python -m pytest -q -n auto --dist loadscope

test-fast: $(VENV)/.installed
	$(BIN)/python -m pytest -q -m "not slow"

# The requirements pyproject.toml gives for each of $(1): "." the package's own, else an extra.
requirements = $(BIN)/python -c 'import sys, tomllib; p = tomllib.load(open("pyproject.toml", "rb"))["project"]; print(*(r for g in sys.argv[1:] for r in (p["dependencies"] if g == "." else p["optional-dependencies"][g])), sep="\n")' $(1)

# An extra of pyproject.toml alone, beside the installed package: `pip install ".[extra]"`
# would build the extension once more.
install_extra = $(call requirements,$(1)) > $(VENV)/$(1)-requirements.txt && $(BIN)/python -m pip install --quiet -r $(VENV)/$(1)-requirements.txt

$(VENV)/.lint-installed: $(VENV)/.installed pyproject.toml
	$(call install_extra,lint)
	touch $@

lint: $(VENV)/.lint-installed
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	cargo fmt --all --check
	cargo clippy --workspace --all-targets -- -D warnings
	$(BIN)/mypy
	$(BIN)/python -m mypy.stubtest ciliahop._core --allowlist .ci/stubtest-allowlist.txt

bench: $(VENV)/.installed
	$(BIN)/python benchmarks/bench_core.py
	$(BIN)/python benchmarks/bench_vs_scipy.py --law printed --duration 30 --scipy-duration 10
	$(BIN)/python benchmarks/bench_vs_scipy.py --law anchored --duration 30 --scipy-duration 2

bench-sweep: $(VENV)/.installed
	$(BIN)/python benchmarks/bench_sweep.py

clean:
	rm -rf $(VENV) target out

# ---- The wheel and the documentation site ----------------------------------------------------
# `make wheel`: an abi3 wheel (one file for Python >= 3.11) in dist/, for users without Rust.
# `make check-wheel`: install that wheel into a fresh environment with no Rust toolchain on PATH
# and run it. `make docs`: execute the tutorial (docs/tutorial.md) and build the site into site/
# with --strict: a broken link or anchor, a missing docstring or a failing cell fails it.
.PHONY: wheel check-wheel notebook docs clean-docs

$(VENV)/.installed-wheel: $(VENV)/.installed pyproject.toml
	$(call install_extra,wheel)
	touch $@

wheel: $(VENV)/.installed-wheel
	rm -f dist/ciliahop-*.whl
	$(BIN)/maturin build --release --out dist

check-wheel: wheel
	bash .ci/check-wheel dist/ciliahop-*-abi3-*.whl

$(VENV)/.installed-docs: $(VENV)/.installed pyproject.toml
	$(call install_extra,docs)
	touch $@

docs/tutorial.ipynb: docs/tutorial.md $(VENV)/.installed-docs
	$(BIN)/jupytext --to ipynb --execute --output $@ docs/tutorial.md

notebook: docs/tutorial.ipynb

docs: docs/tutorial.ipynb mkdocs.yml
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict

clean: clean-docs
clean-docs:
	rm -rf site .cache docs/tutorial.ipynb dist
