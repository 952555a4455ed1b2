# The two commands a newcomer needs (see README):
#   make run    set up, then the main job: the trade study (hpec study) on its defaults
#   make test   set up with the test tools, then the test suite
VENV ?= .venv
PYTEST_ARGS ?=

.PHONY: run test

run:
	scripts/setup.sh peers
	$(VENV)/bin/hpec study

test:
	scripts/setup.sh peers,test
	$(VENV)/bin/python -m pytest -q $(PYTEST_ARGS)
