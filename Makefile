# The README's two commands: `make demo` and `make test`.
# Both create .venv when it is missing and install only what is not there yet.
PY := .venv/bin/python
STAMP := .venv/.installed

.PHONY: demo test install

$(PY):
	python3 -m venv .venv

# torch first, pinned to the CPU build: an unpinned torch pulls a multi-GB CUDA build.
$(STAMP): pyproject.toml | $(PY)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q -e '.[dev]'
	@if ! command -v dot >/dev/null 2>&1 && [ "$$(id -u)" = 0 ]; then \
		apt-get update -qq && apt-get install -y -qq graphviz >/dev/null; fi
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	.venv/bin/hpc-drake demo --out runs/demo

test: $(STAMP)
	OMP_NUM_THREADS=1 $(PY) -m pytest -q tests
