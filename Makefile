# Inspire: `make demo` and `make test` are the two entry points (see README.md).
BUILD ?= build
JOBS ?= $(shell nproc)
DATA_TAR := ../shared/data/lpsb-dev.tar.zst
APT_PACKAGES := build-essential cmake ninja-build pkg-config zstd \
  libassimp-dev libembree-dev libeigen3-dev libnanoflann-dev libtbb-dev libsqlite3-dev \
  nlohmann-json3-dev libcpp-httplib-dev libcli11-dev libspdlog-dev libfmt-dev libqhull-dev \
  libmaxflow-dev libgtest-dev libgmock-dev libbenchmark-dev libosmesa6-dev libstb-dev

.PHONY: all deps configure build test demo bench data clean

all: build

# Idempotent: installs only the Debian packages that are missing.
deps:
	@missing=""; for p in $(APT_PACKAGES); do \
	  dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q "install ok installed" || missing="$$missing $$p"; \
	done; \
	if [ -n "$$missing" ]; then \
	  echo "deps: installing$$missing"; \
	  SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq $$missing; \
	else echo "deps: all Debian packages present"; fi

$(BUILD)/build.ninja:
	cmake -S . -B $(BUILD) -G Ninja

configure: deps $(BUILD)/build.ninja

build: configure
	cmake --build $(BUILD) -j $(JOBS)

# Unpacks the shared labeled library into the build tree (never into the repository).
data: $(BUILD)/data/lpsb/.unpacked
$(BUILD)/data/lpsb/.unpacked:
	@if [ -f $(DATA_TAR) ]; then mkdir -p $(BUILD)/data && tar --zstd -xf $(DATA_TAR) -C $(BUILD)/data && touch $@; \
	else echo "data: $(DATA_TAR) is absent; real-data tests will be skipped"; fi

test: build data
	cd $(BUILD) && ctest --output-on-failure -j $(JOBS) --timeout 900

bench: build data
	$(BUILD)/inspire eval retrieval --library-data $(BUILD)/data/lpsb --json
	@for b in $(BUILD)/*_bench; do [ -x $$b ] && $$b; done

demo: build
	$(BUILD)/inspire demo --workdir $(BUILD)/demo

clean:
	rm -rf $(BUILD)
