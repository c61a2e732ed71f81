# Two commands do all the set-up: `make run` and `make test`.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
NODE_STAMP := node_modules/.installed

.PHONY: run test bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	touch $(STAMP)

# uPlot for the lab bench's plots, CodeMirror for the sheet editor and Swagger UI for /docs, from the npm registry
# (not committed).
# --ignore-scripts: neither needs one, and swagger-ui-dist's @scarf/scarf would phone home.
$(NODE_STAMP): package.json package-lock.json
	npm ci --ignore-scripts --no-audit --no-fund --loglevel=error
	touch $(NODE_STAMP)

# `make run PORT=8080` (or DYNOLAB_PORT) when 8000 is taken; HOST= likewise (127.0.0.1 unless told).
run: $(STAMP) $(NODE_STAMP)
	$(BIN)/dynolab serve $(if $(PORT),--port $(PORT)) $(if $(HOST),--host $(HOST))

# Two workers, a file each at a time (a module's server starts once); the 20 slowest tests are printed
# at the end (pyproject's addopts). scripts/test-setup.sh installs Chromium / starts PostgreSQL where it
# can, and prints DYNOLAB_TEST_NO_POSTGRES=1 when there is none, so those tests skip with the reason.
# One BLAS thread per process: two workers (and their servers) already fill both cores, and a second BLAS
# thread each made a session's matrix exponential ~20 ms instead of ~1 ms on a loaded machine.
test: $(STAMP) $(NODE_STAMP)
	$(BIN)/ruff check .
	$(BIN)/mypy
	env OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 $$(scripts/test-setup.sh) $(BIN)/python -m pytest -n 2 --dist loadfile

bench: $(STAMP) $(NODE_STAMP)
	$(BIN)/python benchmarks/sim_throughput.py
	$(BIN)/python benchmarks/live_sessions.py

clean:
	rm -rf $(VENV) node_modules var
