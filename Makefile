# The two commands of the README: `make demo` and `make test`. Everything else is a helper.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp
OUT    := out

.PHONY: setup demo test quick wheel wheel-check bench clean samples lock test-oldest test-latest

# The venv is installed from the lock (requirements.lock: every dependency, extra and build tool
# pinned with its hashes), then the project itself, editable, built without isolation by the locked
# setuptools (no unpinned download). The wheel's own requirements stay ranges (pyproject.toml).
$(STAMP): pyproject.toml requirements.lock
	$(PYTHON) -m venv $(VENV)
	@echo "installing the locked dependencies (requirements.lock; pip's output in $(VENV)/install.log) ..."
	@$(PY) -m pip install --require-hashes --no-deps -r requirements.lock > $(VENV)/install.log 2>&1 \
	  || { grep -v "^WARNING: Location" $(VENV)/install.log; exit 1; }
	@$(PY) -m pip install --no-deps --no-build-isolation -e . >> $(VENV)/install.log 2>&1 \
	  || { grep -v "^WARNING: Location" $(VENV)/install.log; exit 1; }
	$(PY) -m pip check
	touch $(STAMP)

# `make lock` refreshes requirements.lock (uv, itself locked, from the ranges in pyproject.toml and
# the build tools in requirements/tools.in: every extra, hashes, any platform, Python 3.11); commit it.
LOCK_EXTRAS := --extra test --extra cluster --extra http
lock: $(STAMP)
	$(VENV)/bin/uv pip compile pyproject.toml requirements/tools.in $(LOCK_EXTRAS) --generate-hashes \
	  --python-version 3.11 --universal --no-header --upgrade -o requirements.lock

# The wheel's requirements stay ranges; these install, in a scratch venv (.venv-oldest, .venv-latest),
# the lowest version each range allows (uv's lowest-direct resolution) or the newest, and run the fast
# tier there, its kernels cached apart: an upstream release shows up as a named failure here, not as a
# red main. Tests that track an upstream behaviour say so in their name (test_the_real_*).
RESOLUTION_oldest := lowest-direct
RESOLUTION_latest := highest
test-oldest test-latest: test-%: $(STAMP)
	rm -rf $(VENV)-$*
	$(PYTHON) -m venv $(VENV)-$*
	$(VENV)/bin/uv pip install --quiet --python $(VENV)-$*/bin/python --resolution $(RESOLUTION_$*) \
	  -e ".[test,cluster,http]"
	$(VENV)/bin/uv pip freeze --python $(VENV)-$*/bin/python > $(VENV)-$*/versions.txt
	@echo "== $* versions: $(VENV)-$*/versions.txt"
	NUMBA_CACHE_DIR=$(abspath $(VENV)-$*)/numba-cache $(BYTECODE) $(VENV)-$*/bin/python -m pytest -m "not slow" -n 2 -q -p no:cacheprovider

# the compiled kernels, compiled again whenever a file that defines one changed (else the first
# command or test after an edit compiles, and prints that it does)
KERNEL_SOURCES := $(shell grep -rl --include=*.py "numba" models decoders replay 2>/dev/null)
KERNELS := $(VENV)/.kernels-stamp
$(KERNELS): $(STAMP) $(KERNEL_SOURCES)
	$(PY) -m rigreplay.replay.precompile
	touch $(KERNELS)

setup: $(STAMP) $(KERNELS)

demo: $(STAMP) $(KERNELS)
	$(VENV)/bin/rigreplay export sample_logs/tire2_v10.blf -o $(OUT)/tire2_v10.rrd

# The suite's processes keep their compiled bytecode (__pycache__, git-ignored), as an installed
# package does (pip compiles it): where PYTHONDONTWRITEBYTECODE is set, every one of the suite's
# ~70 processes compiled the project's modules from source and pytest rewrote every test module
# again (measured: 9 % of the CPU of the CLI-heavy test files).
BYTECODE := env -u PYTHONDONTWRITEBYTECODE
# The wheel check runs beside the suite (its output printed after the suite's); either failing fails.
# Three workers on two cores: a worker waiting on a process it started (a log played onto a bus in
# real time, a server, a browser) left a core idle; a third keeps both busy (measured here: the suite
# 108-112 s with -n 2, 98-105 s with -n 3; 1.87 -> 1.97 cores busy; -n 4 spent more CPU, 105 s).
test: $(STAMP) $(KERNELS) test-deps
	$(VENV)/bin/ruff check .
	@nice -n 15 $(PY) .ci/wheel_check.py > $(VENV)/wheel-check.log 2>&1 & wheel=$$!; \
	  $(BYTECODE) $(PY) -m pytest -n 3 --dist worksteal -q --durations=15; suite=$$?; \
	  wait $$wheel; check=$$?; echo "== the wheel check (.ci/wheel_check.py)"; cat $(VENV)/wheel-check.log; \
	  [ $$suite = 0 ] || exit $$suite; [ $$check = 0 ] || { echo "the wheel check failed"; exit $$check; }

# The inner loop: ruff and the tests not marked slow (@pytest.mark.slow), on two workers
# (measured here: 16.7 s; 27.5 s in one process)
quick: $(STAMP) $(KERNELS)
	$(VENV)/bin/ruff check .
	RIGREPLAY_TIMING_GUARD=strict $(BYTECODE) $(PY) -m pytest -m "not slow" -n 2 -q

# The screenshot tests' tools, installed once where missing (as root, with apt-get; npm for
# puppeteer-core): Xvfb and Mesa's software Vulkan driver for the native viewer (tests/web/native.py),
# chromium and Mesa's EGL/llvmpipe for the web viewer (its WebGL drawn on llvmpipe: 8 s of CPU less
# than on chromium's own SwiftShader, which it falls back to). Where they cannot be had, the tests
# that need them skip, saying why.
.PHONY: test-deps
WEBTEST := $(HOME)/.cache/rigreplay-webtest
test-deps:
	@if ! command -v xvfb-run >/dev/null || ! ls /usr/share/vulkan/icd.d/*.json >/dev/null 2>&1 \
	    || ! command -v chromium >/dev/null || ! ls /usr/share/glvnd/egl_vendor.d/*mesa*.json >/dev/null 2>&1; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
	      xvfb mesa-vulkan-drivers chromium fonts-dejavu-core libegl-mesa0 libgl1-mesa-dri >/dev/null; } \
	    || echo "test-deps: apt-get could not install xvfb / chromium (those tests will skip)"; \
	  else echo "test-deps: not root or no apt-get: xvfb / chromium not installed (those tests will skip)"; fi; \
	fi
	@if [ ! -d "$(WEBTEST)/node_modules/puppeteer-core" ] || ! cmp -s tests/web/package.json "$(WEBTEST)/package.json"; then \
	  if command -v npm >/dev/null; then \
	    { mkdir -p "$(WEBTEST)" && cp tests/web/package.json "$(WEBTEST)/" \
	      && cd "$(WEBTEST)" && npm install --no-audit --no-fund --loglevel=error; } \
	    || echo "test-deps: npm could not install puppeteer-core (the web viewer test will skip)"; \
	  else echo "test-deps: no npm: puppeteer-core not installed (the web viewer test will skip)"; fi; \
	fi

# The wheel to hand out: built from a clean copy, its numba kernels compiled in (dist/; .ci/build_wheel.py),
# so an install's first command loads them instead of compiling for half a minute
wheel: $(STAMP) $(KERNELS)
	$(PY) .ci/build_wheel.py -o dist

# What users install: the wheel built from a clean copy, in a clean venv, every command run from elsewhere
wheel-check: $(STAMP) $(KERNELS)
	$(PY) .ci/wheel_check.py

bench: $(STAMP) $(KERNELS)
	for b in bench/bench_*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

clean:
	rm -rf $(VENV) $(VENV)-oldest $(VENV)-latest $(OUT) dist .pytest_cache

# Regenerate sample_logs/ with the project's rig simulator (deterministic: fixed seeds).
SIM = $(VENV)/bin/rigreplay simulate --rig sample_logs/rig.toml
samples: $(STAMP)
	$(SIM) --tire sample_logs/tires/tire2.toml -o sample_logs/tire2_v10.blf --seed 2 --test-id 2
	$(SIM) --tire sample_logs/tires/tire2.toml -o sample_logs/tire2_v10.mcap --seed 2 --test-id 2
	$(SIM) --tire sample_logs/tires/tire2.toml -o sample_logs/tire2_v10_protobuf.mcap --mcap-encoding protobuf --seed 2 --test-id 2
	$(SIM) --tire sample_logs/tires/tire2.toml -o sample_logs/tire2_v10_rawcan.mcap --mcap-encoding can --seed 2 --test-id 2
	$(SIM) --tire sample_logs/tires/tire1.toml -o sample_logs/tire1_v10.asc --seed 1 --test-id 1
	$(SIM) --tire sample_logs/tires/tire1.toml -o sample_logs/tire1_v10.log --seed 1 --test-id 1
	$(SIM) --tire sample_logs/tires/tire2.toml -o sample_logs/tire2_two_events.blf --v0-mps 10 --v0-mps 8 --seed 3 --test-id 3
	$(SIM) --tire sample_logs/tires/tire1.toml -o sample_logs/tire1_coastdown.log --coast-down --seed 4 --test-id 4
	$(SIM) --tire sample_logs/tires/tire_stiff.toml -o sample_logs/tire_stiff_v10.blf --seed 6 --test-id 6
	$(SIM) --tire sample_logs/tires/tire_soft.toml -o sample_logs/tire_soft_v10.blf --seed 7 --test-id 7
	$(SIM) --tire sample_logs/tires/tire2.toml -o sample_logs/tire2_truncated.blf --seed 5 --test-id 5
	$(PY) -c "import pathlib; p = pathlib.Path('sample_logs/tire2_truncated.blf'); b = p.read_bytes(); p.write_bytes(b[: int(len(b) * 0.6)])"
