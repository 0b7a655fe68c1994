# Two commands set up a fresh machine: `make demo` and `make test`.
# Both create the virtual environment in .venv when it is missing.
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp
PYTHON ?= python3
# BROWSER=0: no Chromium install, and the designer's browser test left out (make test BROWSER=0)
BROWSER ?= 1
NO_BROWSER_TEST := $(if $(filter 0,$(BROWSER)),--ignore=tests/test_designer_browser.py,)

.PHONY: demo test test-min lock lint bench analyze certify docs tune tune-compare designer browser clean

$(STAMP): pyproject.toml requirements-dev.lock
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -c requirements-dev.lock -e ".[test,designer]"
	touch $(STAMP)

# the suite on the lowest versions pyproject.toml allows (ci/minimum-versions.txt), in .venv-min
VENV_MIN := .venv-min
test-min: browser
	$(PYTHON) -m venv $(VENV_MIN)
	$(VENV_MIN)/bin/python -m pip install -q --upgrade pip
	$(VENV_MIN)/bin/python -m pip install -q -c ci/minimum-versions.txt -e ".[test,designer]"
	$(VENV_MIN)/bin/python -m pytest -q -n auto --dist loadfile -p no:cacheprovider $(NO_BROWSER_TEST)

# rewrite the development lock from the present .venv (after a deliberate upgrade)
lock: $(STAMP)
	(sed -n '1,3p' requirements-dev.lock; $(PY) -m pip freeze --exclude-editable | grep -v '^quietloop') \
		> requirements-dev.lock.new && mv requirements-dev.lock.new requirements-dev.lock

demo: $(STAMP)
	$(VENV)/bin/quietloop reproduce --json out/reproduce.json --out out

test: $(STAMP) browser
	$(VENV)/bin/ruff check .
	$(VENV)/bin/lint-imports --no-cache
	$(PY) -m pytest -q -n auto --dist loadfile $(NO_BROWSER_TEST)

bench: $(STAMP)
	$(PY) benchmarks/bench_simulate.py
	$(PY) benchmarks/plot_results.py
	$(PY) benchmarks/bench_deploy.py
	$(PY) benchmarks/bench_certify.py
	$(PY) benchmarks/bench_sampled.py
	$(PY) benchmarks/bench_designer.py
	$(PY) benchmarks/bench_interactive.py
	$(PY) benchmarks/goals.py --tune

analyze: $(STAMP)
	$(VENV)/bin/quietloop analyze --json out/analyze.json --out out

# the user guide and the API reference (Sphinx, MyST, numpydoc), warnings are errors; open out/docs/index.html
docs: $(STAMP)
	$(PY) -m sphinx -E -W --keep-going -q -b html docs out/docs

tune: $(STAMP)
	$(VENV)/bin/quietloop tune tune_paper --json out/tune.json --out out

tune-compare: $(STAMP)
	$(PY) benchmarks/bench_tune.py

# the designer page on http://127.0.0.1:5006/ (the paper's r = 5 design; FILE=x.toml for another)
designer: $(STAMP)
	$(VENV)/bin/quietloop designer $(FILE)

# headless Chromium for the designer's browser test (Debian's package; CI runs as root)
browser:
ifeq ($(BROWSER),0)
	@echo "make: BROWSER=0: no Chromium, the designer's browser test is left out"
else
	@command -v chromium >/dev/null 2>&1 || (apt-get update -qq && \
		DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium) || \
		(echo "make: could not install chromium (needs root): install Debian's chromium package, or run make test BROWSER=0 to leave the browser test out"; false)
endif

lint: $(STAMP)
	$(VENV)/bin/ruff check .

clean:
	rm -rf $(VENV) $(VENV_MIN) out .pytest_cache

# certify's exit status is the verdict: 1 (a design unstable) is the expected result here, four of
# the paper's five designs being unstable; 2, 3 or 4 still fail the target
certify: $(STAMP)
	$(VENV)/bin/quietloop certify --json out/certify.json --out out || [ $$? -eq 1 ]
