# drillstring_vibration: one-command set-up, build, demo and tests.
#
#   make demo    # venv + build, then run $(DEMO_CMD)
#   make test    # venv + build, then python -m pytest -q test -n 2 (fresh ROS_DOMAIN_ID per worker)
#   make clean   # remove build/ install/ log/ (make distclean also removes .venv)
#
# Everything is created on demand from requirements.txt (PyPI only) and is idempotent:
# the venv is reinstalled only when requirements.txt changes (hash in a stamp file), the
# colcon build reruns only when package sources are newer than the build stamp.

SHELL := /bin/bash
.SHELLFLAGS := -eo pipefail -c
.DEFAULT_GOAL := help

PYTHON      ?= python3.11
VENV        ?= .venv
VENV_STAMP  := $(VENV)/.requirements.stamp
BUILD_STAMP := install/.drillstring_build.stamp
PYTEST_ARGS ?=
# Both cores; loadscope keeps a module (and its module fixtures) on one worker. PYTEST_JOBS= runs serially.
PYTEST_JOBS ?= -n 2 --dist loadscope
COLCON_ARGS ?=

# The demo's main job: the live system (bringup) at 8x real time, 45 -> 55 rpm through the
# parameter service, one line per event; ends by itself in about two minutes.
DEMO_CMD ?= python -m drillstring_analysis.ros.demo

# Everything that ends up in install/ (new .py files are picked up by the wildcard/find).
BUILD_INPUTS := package.xml setup.py setup.cfg resource/drillstring_vibration \
	$(wildcard config/*.xml config/*.yaml launch/*.launch.py) \
	$(shell find drillstring_sim drillstring_analysis -name '*.py' -not -path '*/__pycache__/*' 2>/dev/null)

# A bash prologue giving the runtime environment: venv, env.sh, the colcon overlay.
ENV_ACTIVATE := source $(VENV)/bin/activate && source tools/env.sh
RUN_IN_ENV   := $(ENV_ACTIVATE) && source install/setup.bash

.PHONY: help venv build demo test clean distclean FORCE

help:
	@echo "targets: venv build demo test clean distclean"
	@echo "  DEMO_CMD='$(DEMO_CMD)'  PYTEST_ARGS='$(PYTEST_ARGS)'"

venv: $(VENV_STAMP)

# Always checked (FORCE), but only rewritten when the requirements hash changes, so targets
# depending on it are rebuilt only after a real reinstall.
$(VENV_STAMP): FORCE
	@want="$$(sha256sum requirements.txt | cut -d' ' -f1) $$($(PYTHON) -c 'import sys; print(sys.version.split()[0])' 2>/dev/null || echo none)"; \
	if [ -x $(VENV)/bin/python ] && [ -f $@ ] && [ "$$(cat $@)" = "$$want" ]; then \
	    echo "venv: $(VENV) up to date"; \
	else \
	    echo "venv: installing requirements into $(VENV) (python: $(PYTHON))"; \
	    start=$$(date +%s); \
	    rm -f $@; \
	    if [ -x $(VENV)/bin/python ] && [ "$$($(VENV)/bin/python -c 'import sys; print(sys.version.split()[0])')" != "$${want#* }" ]; then \
	        echo "venv: python version changed, recreating $(VENV)"; rm -rf $(VENV); \
	    fi; \
	    if [ ! -x $(VENV)/bin/python ]; then $(PYTHON) -m venv $(VENV); fi; \
	    touch $(VENV)/COLCON_IGNORE; \
	    if ! $(VENV)/bin/python -m pip install --disable-pip-version-check -r requirements.txt \
	            > $(VENV)/pip-install.log 2>&1; then \
	        tail -n 60 $(VENV)/pip-install.log; echo "venv: pip install failed (log: $(VENV)/pip-install.log)"; exit 1; \
	    fi; \
	    echo "$$want" > $@; \
	    echo "venv: done in $$(( $$(date +%s) - start )) s"; \
	fi

build: $(BUILD_STAMP)

$(BUILD_STAMP): $(BUILD_INPUTS) $(VENV_STAMP)
	@echo "build: colcon build"
	@source $(VENV)/bin/activate && colcon build --base-paths . --build-base build --install-base install $(COLCON_ARGS)
	@test -x install/drillstring_vibration/lib/drillstring_vibration/modes
	@# One cached numba build per copy of the sources (see drillstring_analysis/cli/compile_kernels.py).
	@$(ENV_ACTIVATE) && python -m drillstring_analysis.cli.compile_kernels
	@$(RUN_IN_ENV) && cd / && python -m drillstring_analysis.cli.compile_kernels
	@touch $@

demo: $(BUILD_STAMP)
	@$(RUN_IN_ENV) && echo "demo: ROS_DOMAIN_ID=$$ROS_DOMAIN_ID profile=$${DRILLSTRING_ACTIVE_DDS_PROFILE:-<Fast DDS defaults>}" \
	    && $(DEMO_CMD)

# A fresh ROS_DOMAIN_ID per run (env.sh derives one when unset); test/conftest.py picks a
# fresh one per session again unless DRILLSTRING_TEST_DOMAIN_ID is given.  The recipe's exit
# status is pytest's.
test: $(BUILD_STAMP)
	@unset ROS_DOMAIN_ID; $(RUN_IN_ENV) && python -m pytest -q test $(PYTEST_JOBS) $(PYTEST_ARGS)

clean:
	rm -rf build install log
	find . -path ./$(VENV) -prune -o -name __pycache__ -type d -prune -exec rm -rf {} +
	rm -rf *.egg-info

distclean: clean
	rm -rf $(VENV)

FORCE:
