# Two commands on a fresh Debian machine: `make demo` and `make test`.
# `make setup` (a dependency of both) installs only what is missing.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
APT_PACKAGES := libegl1 libgl1 libxrender1 libosmesa6
# Speech (fapplayer say): eSpeak NG's library, libespeak-ng.so.1, with its voices.
APT_PACKAGES += espeak-ng
# The viewer's tests (fapplayer view) run the page in headless Chromium on software WebGL.
APT_PACKAGES += chromium

.PHONY: setup system venv node demo test bench golden clean

setup: system venv node

# The GL libraries pyrender needs offscreen: EGL (Mesa llvmpipe on CPU) and OSMesa; eSpeak NG; Chromium.
system:
	@missing=""; for p in $(APT_PACKAGES); do \
	  dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    echo "installing system packages:$$missing"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing >/dev/null; \
	  else \
	    echo "missing system packages:$$missing"; \
	    echo "install them with: sudo apt-get install$$missing"; exit 1; \
	  fi; \
	fi

venv: $(VENV)/.installed

# The exact, tried set (constraints.txt) within pyproject's ranges.
$(VENV)/.installed: pyproject.toml constraints.txt
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -c constraints.txt -e '.[test,cluster,photos]'
	touch $@

# npm's packages (package.json, pinned in package-lock.json): the Khronos glTF validator the export
# tests run, and three.js, which tools/vendor_three.py copies into the package. Without npm the
# validator test skips; the package's own copy of three.js needs nothing.
node: node_modules/.installed

node_modules/.installed: package.json package-lock.json
	@if command -v npm >/dev/null; then npm ci --no-audit --no-fund --loglevel=error && touch $@; \
	else echo "npm is not installed: the glTF validator test will skip (Debian: apt-get install npm)"; fi

demo: setup
	$(PY) -m fapplayer demo --out renders

test: setup
	$(PY) -m pytest -q

bench: setup
	$(PY) -m pip install -q -c constraints.txt -e '.[test,cluster,photos,bench]'
	for b in benchmarks/bench_*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

# Re-render the golden images in tests/golden/ after a deliberate change of the look.
golden: setup
	FAPPLAYER_UPDATE_GOLDEN=1 $(PY) -m pytest -q tests/test_golden.py

clean:
	rm -rf $(VENV) build src/*.egg-info .pytest_cache node_modules
