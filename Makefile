# Two commands on a fresh clone:  make paper   and   make test
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
FMUS   := build/AUVController.fmu build/AUVPlant.fmu build/ReferenceTrajectory.fmu
FMU_SOURCES := build_fmu.py LICENSE harness/osp.py harness/ssp.py harness/refresults.py harness/cases.py harness/master.py $(shell find fmu_src plant -name '*.py' -o -name '*.html' -o -name '*.c' -o -name '*.h')

.PHONY: all setup fmus test paper bench clean

all: fmus

setup: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -e '.[test]'
	touch $@

build/.fmus: $(STAMP) $(FMU_SOURCES)
	$(PY) build_fmu.py --out build
	touch $@

fmus: build/.fmus

test: fmus
	$(PY) -m pytest -q

paper: fmus
	$(PY) -m harness paper

bench: fmus
	$(PY) -m harness bench

clean:
	rm -rf build results
