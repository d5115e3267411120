# The two commands of the README: `make demo` and `make test`. Both set up .venv on a fresh machine.
PY ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo robot-demo test lint weights weights-any-look setup system-deps clean

setup: $(STAMP)

# open3d's wheel links against libGL and libusb, which Debian must provide.
system-deps:
	@missing=""; \
	for lib in libGL.so.1 libusb-1.0.so.0; do \
	  ldconfig -p 2>/dev/null | grep -q "$$lib" || missing="$$missing $$lib"; \
	done; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = "0" ] && command -v apt-get >/dev/null; then \
	    echo "installing libgl1 libusb-1.0-0 (missing:$$missing)"; \
	    apt-get install -y -q libgl1 libusb-1.0-0 >/dev/null 2>&1 || \
	      { apt-get update -q >/dev/null && apt-get install -y -q libgl1 libusb-1.0-0 >/dev/null; }; \
	  else \
	    echo "error: missing$$missing; run: sudo apt-get install libgl1 libusb-1.0-0" >&2; exit 2; \
	  fi; \
	fi

$(STAMP): pyproject.toml | system-deps
	@command -v $(PY) >/dev/null || { echo "error: $(PY) not found (skincal needs Python 3.11)" >&2; exit 2; }
	@test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	# torch pinned first (CPU build) so nothing later pulls a CUDA build
	$(BIN)/python -m pip install -q torch==2.13.0
	$(BIN)/python -m pip install -q -e .[dev]
	@touch $(STAMP)

test: system-deps $(STAMP)
	$(BIN)/python -m pytest -q

demo: system-deps $(STAMP)
	$(BIN)/skincal demo --out demo-output

# The twin's whole robot (needs the iCub reference files, SKINCAL_ICUB_DATA or ../shared/data/icub).
robot-demo: system-deps $(STAMP)
	$(BIN)/skincal robot demo --out robot-demo-output

# The shipped detector weights, reproduced from the twin (seeded; about 60 minutes on 2 cores).
weights: $(STAMP)
	$(BIN)/skincal train --twin --twin-scenes 6 --network cnn4 --optimizer adam \
	  --schedule cosine --epochs 20 --dense-seeds 3 \
	  --bootstrap 3 --bootstrap-scenes 10 --bootstrap-epochs 6 --gate hsv \
	  --verifier-scenes 320 --verifier-epochs 20 --seed 0 \
	  --out src/skincal/detect/weights/default.pt

# The shipped any-look weights: every skin look of the twin, drawn widely, recoloured at random,
# no colour gate, hard negatives mined over the whole frame (seeded; about 20 minutes on 2 cores).
weights-any-look: $(STAMP)
	$(BIN)/skincal train --twin --twin-scenes 6 --skin-looks twin,plain,gold,copper,dark \
	  --gate any --colour-maps 0.7 --mine-without-depth --network cnn4 --optimizer adam \
	  --schedule cosine --epochs 16 --bootstrap 2 --bootstrap-scenes 8 --bootstrap-epochs 3 \
	  --verifier-scenes 40 --verifier-epochs 12 --seed 0 \
	  --out src/skincal/detect/weights/any_look.pt

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks scripts
	$(BIN)/ruff format --check src tests benchmarks scripts

clean:
	rm -rf $(VENV) demo-output robot-demo-output .pytest_cache
