# granpiston: two commands do everything on a fresh machine with Python >= 3.11 and pip.
#   make run    create .venv if needed, install, run the main job (the fig1 scene)
#   make test   install the test dependencies and run the whole test suite
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
OUT    ?= runs

.PHONY: run test install bench clean help

help:
	@echo "make run    - install into $(VENV) and run the fig1 scene -> $(OUT)/fig1.h5"
	@echo "make test   - install test extras and run the test suite"
	@echo "make bench  - run the benchmarks (prints their figures)"

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	@touch $@

$(VENV)/.installed-test: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test]'
	@touch $(VENV)/.installed $@

install: $(VENV)/.installed

run: $(VENV)/.installed
	@mkdir -p $(OUT)
	$(BIN)/granpiston run fig1 -o $(OUT)/fig1.h5 --overwrite

# pytest exits 5 when it collected no test: that is a failure here, never a silent pass.
test: $(VENV)/.installed-test
	$(BIN)/python -m pytest -q

bench: $(VENV)/.installed-test
	$(BIN)/python benchmarks/run_all.py

clean:
	rm -rf $(OUT) .pytest_cache build *.egg-info
