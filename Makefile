# The two commands a newcomer needs (see README):
#   make run    set up, then the main job (until the trade study lands: hpec info + hpec bench stream)
#   make test   set up with the test tools, then the test suite
VENV ?= .venv
PYTEST_ARGS ?=

.PHONY: run test

run:
	scripts/setup.sh peers
	$(VENV)/bin/hpec info
	$(VENV)/bin/hpec bench stream --backend all

test:
	scripts/setup.sh peers,test
	$(VENV)/bin/python -m pytest -q $(PYTEST_ARGS)
