# Two commands on a fresh clone:  make paper   and   make test
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
FMUS   := build/AUVController.fmu build/AUVPlant.fmu build/ReferenceTrajectory.fmu build/NavigationSensors.fmu
# the build (build_fmu.py, fmubuild/) reads only these; the step after it (reference
# results, OSP/SSP packages) is the harness's and does not rebuild the FMUs
FMU_SOURCES := build_fmu.py LICENSE $(wildcard fmubuild/*.py) $(shell find fmu_src plant -name '*.py' -o -name '*.html' -o -name '*.c' -o -name '*.h' -o -name '*.md')
POSTBUILD_SOURCES := $(wildcard harness/cosim/*.py) harness/cases.py harness/metrics.py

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

build/.postbuild: build/.fmus $(POSTBUILD_SOURCES)
	$(PY) -m harness.cosim.postbuild build
	touch $@

fmus: build/.postbuild

test: fmus
	$(PY) -m pytest -q

paper: fmus
	$(PY) -m harness paper

bench: fmus
	$(PY) -m harness bench

clean:
	rm -rf build results
