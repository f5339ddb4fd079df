# `make run`: the main job. `make test`: the tests. `make test-portable`: the reproducibility
# tests again under other BLAS settings. `make docs`: the documentation site, built strict.
# `make docs-images`: docs/paper.png and docs/rerun.png drawn again. All create .venv on first use.
# Open3D comes from the cpu extra (open3d-cpu on Linux x86_64); see pyproject.toml.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
DOCS_STAMP := $(VENV)/.installed-docs

.PHONY: run test test-portable bench docs docs-images clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[cpu,test]'
	touch $(STAMP)

# Exit status 1 is a verdict (holes or failed links, printed above), not a failed job.
run: $(STAMP)
	$(BIN)/uwcover run scenes/paper.toml --out runs/paper; s=$$?; [ $$s -le 1 ] || exit $$s

# One pytest worker per core. --dist loadscope keeps each module's tests on one worker: a
# module's fixtures (a Dask cluster, a built wheel and venv, an engine run) are made once, not
# once per worker. The 20 slowest tests are listed: where to look when the suite slows down.
# The tests start many Python processes: where the environment forbids bytecode files
# (PYTHONDONTWRITEBYTECODE=1, as on CI's machine) each one compiled uwcover's modules again.
# (__pycache__ is ignored by git and left out of the sdist.)
test: $(STAMP)
	$(BIN)/lint-imports
	PYTHONDONTWRITEBYTECODE= $(BIN)/python -m pytest -q -n auto --dist loadscope --no-loadscope-reorder --durations=20

# The stored fixtures and the planners promise the same numbers for any BLAS kernel and thread
# count: `make test` ran them as this machine picks; here once on OpenBLAS's generic x86-64
# kernel with one thread, once on the default kernel with two. One pytest process each, so the
# thread count is the one named.
PORTABLE := tests/test_fixtures.py tests/test_blueprint.py tests/test_planned.py tests/test_fitted.py \
            tests/test_portable.py tests/test_ties.py
test-portable: $(STAMP)
	@echo "== portable 1/2: OPENBLAS_CORETYPE=Prescott OPENBLAS_NUM_THREADS=1 (generic kernel, 1 thread)"
	OPENBLAS_CORETYPE=Prescott OPENBLAS_NUM_THREADS=1 $(BIN)/python -m pytest -q -p no:cacheprovider $(PORTABLE)
	@echo "== portable 2/2: OPENBLAS_NUM_THREADS=2 (default kernel, 2 threads)"
	env -u OPENBLAS_CORETYPE OPENBLAS_NUM_THREADS=2 $(BIN)/python -m pytest -q -p no:cacheprovider $(PORTABLE)

bench: $(STAMP)
	$(BIN)/python bench/engine.py
	$(BIN)/python bench/verify.py
	$(BIN)/python bench/record.py

# The site (mkdocs.yml, pages in docs/, the API reference from the docstrings) into runs/site/;
# --strict: a warning (a broken link or anchor, a missing snippet, an object mkdocstrings cannot
# find) fails it. The test extra pulls the docs extra too (tests/test_docs.py builds the site).
$(DOCS_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[cpu,docs]'
	touch $(DOCS_STAMP)

docs: $(DOCS_STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict
	@echo "open runs/site/index.html"

# docs/paper.png (the figure of `make run`) and docs/rerun.png (the Rerun viewer at the end of
# that run, headless: needs Debian's xvfb and mesa-vulkan-drivers).
docs-images: $(STAMP)
	$(BIN)/uwcover run scenes/paper.toml --out runs/docs; s=$$?; [ $$s -le 1 ] || exit $$s
	cp runs/docs/figure.png docs/paper.png
	# The viewer as users get it: the blueprint the recording carries (it follows the run to
	# its end). A fresh HOME each time: the viewer remembers its last window size. The screen
	# is larger than the window so the pointer, at its centre, hovers over nothing.
	HOME=$$(mktemp -d) xvfb-run -a -s "-screen 0 3000x2000x24" $(BIN)/rerun runs/docs/recording.rrd \
	    --window-size 1400x860 --screenshot-to runs/docs/rerun.png
	$(BIN)/python -c "from PIL import Image; im = Image.open('runs/docs/rerun.png').convert('RGB'); \
	im.resize((1400, im.height * 1400 // im.width), Image.LANCZOS).save('docs/rerun.png', optimize=True)"

clean:
	rm -rf $(VENV) runs .pytest_cache
