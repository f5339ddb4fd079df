# `make run`: the main job. `make test`: the tests. Both create .venv on first use.
# Open3D comes from the cpu extra (open3d-cpu on Linux x86_64); see pyproject.toml.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: run test bench clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[cpu,test]'
	touch $(STAMP)

# Exit status 1 is a verdict (holes or failed links, printed above), not a failed job.
run: $(STAMP)
	$(BIN)/uwcover run scenes/paper.toml --out runs/paper; s=$$?; [ $$s -le 1 ] || exit $$s

test: $(STAMP)
	$(BIN)/lint-imports
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python bench/engine.py
	$(BIN)/python bench/verify.py
	$(BIN)/python bench/record.py

clean:
	rm -rf $(VENV) runs .pytest_cache
