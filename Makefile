# One-command setup and the project's entry points in the pip environment (.venv).
# `make setup` is idempotent: each step re-runs only when its inputs changed.
# On a full ROS 2 install use colcon instead (see README).

PYTHON ?= python3
# uv installs the pinned wheels (the same versions, the same files as pip) in under a minute where
# pip takes about six; pip is the fallback when uv cannot be installed or fails.
UV_VERSION := 0.13.15
VENV := .venv
PY := $(VENV)/bin/python
STAMPS := $(VENV)/.mi-stamps
PY_PACKAGES := mi_common mi_fdm mi_controller mi_sensor mi_planner mi_lab mi_bringup
MSGS := $(wildcard src/mi_interfaces/msg/*.msg)
PY_PACKAGE_META := $(foreach p,$(PY_PACKAGES),src/$(p)/setup.py src/$(p)/setup.cfg src/$(p)/package.xml)

.PHONY: setup test lint run lock clean

LIBRARY := src/mi_planner/mi_planner/data/library.npz
CONNECTIONS := src/mi_planner/mi_planner/data/connections.npz
AGILE_LIBRARY := src/mi_planner/mi_planner/data/library_agile.npz
AGILE_CONNECTIONS := src/mi_planner/mi_planner/data/connections_agile.npz

setup: $(STAMPS)/interfaces $(STAMPS)/tf2_msgs $(STAMPS)/packages $(STAMPS)/kernels $(CONNECTIONS) $(AGILE_CONNECTIONS)

$(STAMPS)/deps: requirements.lock tools/system_packages.sh
	@tools/system_packages.sh $(PYTHON)
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@touch $(VENV)/COLCON_IGNORE  # keep `colcon build` at the root out of the venv
	@$(PY) -m pip install --quiet --disable-pip-version-check uv==$(UV_VERSION) \
	  && $(VENV)/bin/uv pip install --quiet --python $(PY) -r requirements.lock \
	  || { echo 'make setup: uv failed; installing with pip (slower)' >&2; \
	       $(PY) -m pip install --quiet --disable-pip-version-check -r requirements.lock; }
	@mkdir -p $(STAMPS) && touch $@

# mi_interfaces is built with CMake straight into the venv prefix, which the wheels already use as
# their ROS prefix (libraries in .venv/lib, Python modules in site-packages, ament index in share).
# $(call install_interfaces,<package source dir>,<package name>)
define install_interfaces
	AMENT_PREFIX_PATH=$(abspath $(VENV)) CMAKE_PREFIX_PATH=$(abspath $(VENV)) \
	  cmake -S $(1) -B $(VENV)/build/$(2) -DBUILD_TESTING=OFF \
	    -DCMAKE_INSTALL_PREFIX=$(abspath $(VENV)) -DPython3_EXECUTABLE=$(abspath $(PY)) \
	    --log-level=WARNING > $(VENV)/build-$(2).log
	cmake --build $(VENV)/build/$(2) -j2 >> $(VENV)/build-$(2).log
	cmake --install $(VENV)/build/$(2) >> $(VENV)/build-$(2).log
	@touch $@
endef
INTERFACE_CMAKE := src/mi_interfaces/cmake/wheel_include_dirs.cmake
$(STAMPS)/interfaces: $(STAMPS)/deps $(MSGS) src/mi_interfaces/CMakeLists.txt src/mi_interfaces/package.xml $(INTERFACE_CMAKE)
	$(call install_interfaces,src/mi_interfaces,mi_interfaces)

# tf2_msgs (for /tf), which the wheels lack: tools/pip_interfaces/README.md
TF2_MSGS := tools/pip_interfaces/tf2_msgs
$(STAMPS)/tf2_msgs: $(STAMPS)/deps $(wildcard $(TF2_MSGS)/msg/*.msg) $(TF2_MSGS)/CMakeLists.txt $(TF2_MSGS)/package.xml $(INTERFACE_CMAKE)
	$(call install_interfaces,$(TF2_MSGS),tf2_msgs)

# The Python packages are installed editable: source changes need no reinstall. Their setup.cfg
# puts executables into lib/<package> (where `ros2 run` looks); link them onto the venv's PATH.
$(STAMPS)/packages: $(STAMPS)/deps $(PY_PACKAGE_META)
	$(PY) -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation \
	  $(foreach p,$(PY_PACKAGES),-e src/$(p))
	@for exe in $(VENV)/lib/mi_*/*; do ln -sf "$$(realpath $$exe)" $(VENV)/bin/; done
	@touch $@

# The numba kernels of the flight model and the controller, compiled into their caches once
# (mi_fdm.compile_kernels, mi_controller.compile_kernels); otherwise the first node and test
# processes of a fresh checkout each compile them at start.
KERNELS := $(addprefix src/mi_fdm/mi_fdm/,air.py atmosphere.py model.py simulator.py \
  compile_kernels.py) $(addprefix src/mi_controller/mi_controller/,reference.py compile_kernels.py)
$(STAMPS)/kernels: $(KERNELS) | $(STAMPS)/packages
	$(PY) -m mi_fdm.compile_kernels
	$(PY) -m mi_controller.compile_kernels
	@touch $@

# The full eq. 1 connection library is derived data (deterministic, ~30 s): built here, not committed.
# The code that orders and splices the rows is an input too (a tally names the file it counted on),
# and so is this Makefile, which holds the stride: every 5th sample of each maneuver for the
# gentle library (docs/results/pruning/stride.md: 92.5 % of the Fig. 6 fields against 82.5 % at
# stride 10; strides 1-3 add nothing measurable at 2.6-22 times the size).
CONNECTION_CODE := src/mi_planner/mi_planner/connections.py src/mi_lab/mi_lab/connection_search.py \
  Makefile
$(CONNECTIONS): $(LIBRARY) $(CONNECTION_CODE) | $(STAMPS)/packages
	$(VENV)/bin/mi connections build $(LIBRARY) --out $@ --stride 5 --overwrite

# The same for the agile library (issue 13), with the same weights (they come from the aircraft).
$(AGILE_CONNECTIONS): $(AGILE_LIBRARY) $(CONNECTION_CODE) | $(STAMPS)/packages
	$(VENV)/bin/mi connections build $(AGILE_LIBRARY) --out $@ --stride 10 --overwrite

lint: setup
	$(PY) -m ruff check src tests bench tools

# The suite runs on TEST_WORKERS pytest-xdist processes. Every file that starts node processes is
# in one group (tests/conftest.py), so one worker flies the graphs one after another while the
# other takes the remaining files, a file per worker at a time (a module's fixtures are made
# once): two graphs at once on the 2 cores, each at about 10x real time, stalled each other's
# processes for tens to hundreds of ms and failed timing and discovery waits (three CI
# rehearsals, 2026-12-22, with `--dist loadfile`); one graph beside the other tests did not.
TEST_WORKERS ?= 2
test: lint
	$(PY) -m pytest tests -n $(TEST_WORKERS) --dist loadgroup

# The main job: the four nodes fly the default field (seed 3) with a recording under bags/.
run: setup
	$(VENV)/bin/mi run

# Regenerate requirements.lock from requirements.in in a scratch venv.
lock:
	rm -rf $(VENV)-lock && $(PYTHON) -m venv $(VENV)-lock
	$(VENV)-lock/bin/pip install --quiet -r requirements.in
	$(VENV)-lock/bin/python tools/freeze_lock.py > requirements.lock
	rm -rf $(VENV)-lock

clean:
	rm -rf $(VENV) build install log
