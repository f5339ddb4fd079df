# `make run`: the main job. `make test`: the tests. Both create .venv on first use.
# Open3D comes from the cpu extra (open3d-cpu on Linux x86_64); see pyproject.toml.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: run test bench docs clean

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

# docs/paper.png (the figure of `make run`) and docs/rerun.png (the Rerun viewer at the end of
# that run, headless: needs Debian's xvfb and mesa-vulkan-drivers).
docs: $(STAMP)
	$(BIN)/uwcover run scenes/paper.toml --out runs/docs; s=$$?; [ $$s -le 1 ] || exit $$s
	cp runs/docs/figure.png docs/paper.png
	$(BIN)/python -c "import rerun.blueprint as b; b.Blueprint(b.Horizontal(b.Vertical(\
	b.TimeSeriesView(name='Coverage estimate', origin='/metrics/coverage_estimate'), \
	b.TimeSeriesView(name='Robots placed', origin='/metrics/robots_placed'), \
	b.TimeSeriesView(name='Localization error [m]', origin='/metrics/localization_error')), \
	b.Spatial3DView(origin='/', name='Deployment (paper scene, end of run)'), column_shares=[1, 1.8]), \
	b.TimePanel(play_state='following', timeline='sim_time', state='collapsed'), \
	collapse_panels=True).save('uwcover', 'runs/docs/end.rbl')"
	xvfb-run -a -s "-screen 0 1600x1000x24" $(BIN)/rerun runs/docs/recording.rrd runs/docs/end.rbl \
	    --window-size 1400x860 --screenshot-to runs/docs/rerun.png
	$(BIN)/python -c "from PIL import Image; im = Image.open('runs/docs/rerun.png').convert('RGB'); \
	im.resize((1400, im.height * 1400 // im.width), Image.LANCZOS).save('docs/rerun.png', optimize=True)"

clean:
	rm -rf $(VENV) runs .pytest_cache
