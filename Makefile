# The two commands a newcomer needs:  make demo   (main job, on the emulator)
#                                     make test   (every test)
# Both create .venv and build what they need on first use.
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed

.PHONY: demo test test-fast lint format format-check bench bench-control venv sil header protocol firmware clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[dev]'
	touch $(STAMP)

venv: $(STAMP)

sil: $(STAMP)
	$(MAKE) -C firmware sil

demo: $(STAMP) sil
	$(BIN)/edarm demo $(DEMO_ARGS)

# ADRC against PD over plant variants: prints each must-show figure (docs/design.md). --full: all variants.
bench-control: $(STAMP) sil
	$(BIN)/python -m edarm.control_bench $(BENCH_CONTROL_ARGS)

test: $(STAMP) sil lint
	$(BIN)/python -m pytest $(PYTEST_ARGS)

# The inner loop while changing code: every test except those marked `slow` (wheel installs, the
# 10,000-line property test, long robot / bench runs; docs/development.md). Narrow it further
# with PYTEST_ARGS, e.g. `make test-fast PYTEST_ARGS=tests/protocol`. `make test` runs them all.
test-fast: $(STAMP) sil
	$(BIN)/python -m pytest -m "not slow" $(PYTEST_ARGS)

# ruff lint (rules in pyproject.toml) and the source layout check; part of `make test`
lint: $(STAMP) format-check
	$(BIN)/ruff check .

# Source layout: ruff format (Python, [tool.ruff.format]) and clang-format (C/C++, .clang-format;
# generated headers excluded by .clang-format-ignore). Both are pinned in the dev extra, so every
# machine lays the code out alike. `make format` rewrites; `make format-check` fails on a difference.
CLANG_FORMAT ?= $(BIN)/clang-format
# C/C++ files in the checkout: tracked and new ones, deleted ones left out (find when not a git clone).
CXX_SOURCES = { git ls-files -co --exclude-standard -- '*.c' '*.h' '*.cpp' '*.ino' 2>/dev/null \
                || find firmware hil_sim/native tests -name build -prune -o -type f \( -name '*.c' -o -name '*.h' \
                   -o -name '*.cpp' -o -name '*.ino' \) -print; } | while read -r f; do [ -f "$$f" ] && echo "$$f"; done
HAVE_CLANG_FORMAT = command -v "$(CLANG_FORMAT)" >/dev/null 2>&1
NO_CLANG_FORMAT = echo "skipped: C/C++ layout ($(CLANG_FORMAT) not found; \`pip install -e '.[dev]'\` installs the pinned clang-format, or set CLANG_FORMAT=/path/to/clang-format)"

format: $(STAMP)
	$(BIN)/ruff format .
	@if $(HAVE_CLANG_FORMAT); then $(CXX_SOURCES) | xargs -r "$(CLANG_FORMAT)" -i && echo "clang-format: C/C++ sources laid out"; \
	else $(NO_CLANG_FORMAT); fi

format-check: $(STAMP)
	@$(BIN)/ruff format --check . || { echo "Python layout differs from [tool.ruff.format]: run \`make format\`" >&2; exit 1; }
	@if $(HAVE_CLANG_FORMAT); then $(CXX_SOURCES) | xargs -r "$(CLANG_FORMAT)" --dry-run -Werror \
	  && echo "clang-format: C/C++ layout as .clang-format says" \
	  || { echo "C/C++ layout differs from .clang-format: run \`make format\`" >&2; exit 1; }; \
	else $(NO_CLANG_FORMAT); fi

# Real-time figures: Cortex-M3 tick cost per scenario, cross-build size, emulator speed.
bench: $(STAMP) sil
	$(BIN)/python benchmarks/bench.py $(BENCH_ARGS)

header: $(STAMP)
	$(BIN)/edarm-design emit config/ed7220c.toml -o firmware/core/generated/edarm_gains.h

# The flashable Due image with arduino-cli and the pinned arduino:sam core
# (firmware/build/due/edarm_due.ino.bin); says how to install arduino-cli when it is missing.
firmware: $(STAMP)
	$(MAKE) -C firmware due

# Protocol tables (C++ header, Python tables, docs/protocol.md tables) from protocol/protocol.toml.
protocol: $(STAMP)
	$(BIN)/edarm-design protocol

# Fuzz campaign on the protocol + board (libFuzzer, ASan, UBSan, oracle): FUZZ_RUNS executions
# (default 10 M, about an hour on one core); needs clang. `make test` runs a short one.
FUZZ_RUNS ?= 10000000
fuzz:
	$(MAKE) -C firmware/fuzz run RUNS=$(FUZZ_RUNS)

clean:
	rm -rf $(VENV) firmware/build

# ---- the oldest supported Python (pyproject requires-python): the whole suite again on 3.10
# PY310 = the first of python3.10 / pyenv's 3.10 that runs; `make test-oldest` says how to get one.
PY310   ?= $(shell for p in python3.10 $(HOME)/.pyenv/versions/3.10*/bin/python3.10; do \
             "$$p" -c 'import sys; assert sys.version_info[:2] == (3, 10)' >/dev/null 2>&1 && { echo "$$p"; break; }; done)
VENV310 := .venv310
STAMP310 := $(VENV310)/.installed

.PHONY: test-oldest
$(STAMP310): pyproject.toml
	@if [ -z "$(PY310)" ]; then echo "python3.10 not found: install Python 3.10 (the oldest edarm supports) or set PY310=/path/to/python3.10" >&2; exit 2; fi
	$(PY310) -m venv $(VENV310)
	$(VENV310)/bin/pip install --quiet --upgrade pip
	$(VENV310)/bin/pip install --quiet -e '.[dev]'
	touch $(STAMP310)

test-oldest: $(STAMP310) sil
	$(VENV310)/bin/python -m pytest $(PYTEST_ARGS)

.PHONY: print-py310
print-py310:
	@echo $(PY310)
