# edarm firmware builds. Run from the repo root as `make -C firmware <target>`.
#   sil    build/libedarm_sil.so: the core behind the C ABI (firmware/sil/edarm_sil.h)
#   check  host g++ -std=c++11 -Wall -Wextra -Werror over the core (and SIL)
#   arm    arm-none-eabi-g++ build of the core + a tiny main: prints flash/RAM, fails on
#          malloc / operator new / double helpers (__aeabi_d*) in the image
#   glue   the Due sketch + HAL against the stand-in Arduino.h (tests/arduino_stub), host
#          g++ and (if installed) arm-none-eabi-g++; proves it compiles, not that it runs
#   tests  build and run every tests/test_*.cpp (one binary each)
#   image  FULL image link with arm-none-eabi: glue + core + a stand-in of the SAM core's
#          startup/libsam/wiring (tests/sam_image) + newlib-nano; prints flash/RAM, fails
#          above 64 KB / 16 KB or on heap, stdio, exceptions or double helpers in the image
#   due    the flashable .bin with arduino-cli and the real arduino:sam core (sketch.yaml)
# Every object depends on the headers it includes (-MMD), the generated gains header too.

CXX       ?= g++
ARM_CXX   ?= arm-none-eabi-g++
ARM_SIZE  ?= arm-none-eabi-size
ARM_NM    ?= arm-none-eabi-nm
BUILD     := build
VENV_BIN  := ../.venv/bin
CONFIG    := ../config/ed7220c.toml
GAINS     := core/generated/edarm_gains.h

CORE_SRCS := $(sort $(wildcard core/*.cpp))

WARN      := -Wall -Wextra -Werror -Wdouble-promotion
HOST_STD  := -std=c++11 -fno-exceptions -fno-rtti
HOST_FLAGS = $(HOST_STD) $(WARN) $(CORE_DEFS) -O2 -g -MMD -MP -MT $@ -MF $@.d
TEST_FLAGS = $(HOST_STD) -Wall -Wextra -Werror $(CORE_DEFS) -O2 -g -MMD -MP -MT $@ -MF $@.d
ARM_CFLAGS := -std=gnu++11 -Os -mcpu=cortex-m3 -mthumb -fno-exceptions -fno-rtti \
             -ffunction-sections -fdata-sections $(WARN) $(CORE_DEFS)
ARM_FLAGS = $(ARM_CFLAGS) -MMD -MP -MT $@ -MF $@.d

SIL_OBJS  := $(patsubst core/%.cpp,$(BUILD)/sil/core/%.o,$(CORE_SRCS)) $(BUILD)/sil/edarm_sil.o
HOST_OBJS := $(patsubst core/%.cpp,$(BUILD)/host/core/%.o,$(CORE_SRCS))
ARM_OBJS  := $(patsubst core/%.cpp,$(BUILD)/arm/core/%.o,$(CORE_SRCS)) $(BUILD)/arm/arm_size_main.o
TEST_SRCS := $(sort $(wildcard tests/test_*.cpp))
TEST_BINS := $(patsubst tests/%.cpp,$(BUILD)/tests/%,$(TEST_SRCS))
GLUE_SRCS := $(sort $(wildcard edarm_due/*.cpp))
STUB_DIR  := tests/arduino_stub

.PHONY: all sil check arm arm-bench symcheck glue glue-host glue-arm tests image image-sizecheck image-symcheck due clean
all: sil check tests

# ---- generated gains header: regenerated when the robot config changes
$(GAINS): $(CONFIG)
	@if [ -x $(VENV_BIN)/edarm-design ]; then \
	  echo "regenerating $@ from $(CONFIG)"; \
	  $(VENV_BIN)/edarm-design emit $(CONFIG) -o $@; \
	else \
	  echo "error: $@ is older than $(CONFIG) and edarm-design is not installed (run 'make venv' at the repo root)" >&2; exit 2; \
	fi

# ---- SIL shared library
# Optimised as a release (the emulator's speed is the firmware tick's speed): -O3 and link-time
# optimisation across the core's files (-flto=auto: GCC and clang, no serial-LTRANS warning); no -march,
# the library must run on any x86-64. hil_sim/native_build.py repeats these for a wheel.
SIL_OPT   := -O3 -flto=auto
sil: $(BUILD)/libedarm_sil.so
$(BUILD)/libedarm_sil.so: $(SIL_OBJS)
	$(CXX) -shared $(SIL_OPT) -o $@.$$$$.tmp $^ && mv $@.$$$$.tmp $@
$(BUILD)/sil/core/%.o: core/%.cpp $(GAINS) Makefile
	@mkdir -p $(dir $@)
	$(CXX) $(HOST_FLAGS) $(SIL_OPT) -fPIC -fvisibility=hidden -c $< -o $@.$$$$.tmp && mv $@.$$$$.tmp $@
$(BUILD)/sil/edarm_sil.o: sil/edarm_sil.cpp $(GAINS) Makefile
	@mkdir -p $(dir $@)
	$(CXX) $(HOST_FLAGS) $(SIL_OPT) -fPIC -DEDARM_SIL_BUILD -c $< -o $@.$$$$.tmp && mv $@.$$$$.tmp $@

# ---- host warning check (the same flags the SIL uses, plus -pedantic)
check: $(HOST_OBJS) $(BUILD)/sil/edarm_sil.o
	$(CXX) $(HOST_STD) $(WARN) -pedantic $(CORE_DEFS) -fsyntax-only sil/edarm_sil.cpp
	@echo "check: core compiles warning-free with host $(CXX) -std=c++11 $(WARN)"
$(BUILD)/host/core/%.o: core/%.cpp $(GAINS) Makefile
	@mkdir -p $(dir $@)
	$(CXX) $(HOST_FLAGS) -pedantic -c $< -o $@.$$$$.tmp && mv $@.$$$$.tmp $@

# ---- Cortex-M3 cross build: size and forbidden symbols
arm: $(BUILD)/arm/edarm_core.elf
	@$(ARM_SIZE) $<
	@$(ARM_SIZE) -A $< | awk '/^\.(text|rodata|ARM|init_array|data)/ {f+=$$2} /^\.(data|bss)/ {r+=$$2} \
	  END {printf "arm: flash %d bytes (of 524288), RAM %d bytes static (of 98304)\n", f, r}'
	@$(MAKE) --no-print-directory symcheck ELF=$<

# Image for the per-tick cost benchmark (tests/firmware/bench_firmware_tick_m3.py).
arm-bench: $(BUILD)/arm/edarm_bench.elf
	@$(MAKE) --no-print-directory symcheck ELF=$<
$(BUILD)/arm/edarm_bench.elf: $(patsubst core/%.cpp,$(BUILD)/arm/core/%.o,$(CORE_SRCS)) $(BUILD)/arm/arm_bench_main.o
	$(ARM_CXX) -mcpu=cortex-m3 -mthumb -nostartfiles --specs=nano.specs --specs=nosys.specs \
	  -Wl,--gc-sections -Wl,-e,bench_entry -o $@.$$$$.tmp $^ -lm && mv $@.$$$$.tmp $@
$(BUILD)/arm/arm_bench_main.o: tests/arm_bench_main.cpp $(GAINS) Makefile
	@mkdir -p $(dir $@)
	$(ARM_CXX) $(ARM_FLAGS) -c $< -o $@.$$$$.tmp && mv $@.$$$$.tmp $@

# Heap and double-precision soft-float helpers must not be linked (defined or referenced).
FORBIDDEN_SYMBOLS := malloc|_malloc_r|free|_free_r|calloc|realloc|_Zn[wa][jm].*|__aeabi_d[a-z0-9]+|__aeabi_[fiul]+2d|__aeabi_d2[a-z]+
symcheck:
	@test -n "$(ELF)" || { echo "usage: make symcheck ELF=file" >&2; exit 2; }
	@if $(ARM_NM) $(ELF) | grep -E ' [TtUWw] ($(FORBIDDEN_SYMBOLS))$$'; then \
	  echo "arm: FAIL: heap or double-precision helpers in $(ELF) (symbols above)" >&2; exit 1; \
	else echo "arm: no malloc / operator new / __aeabi_d* in $(ELF)"; fi

$(BUILD)/arm/edarm_core.elf: $(ARM_OBJS)
	$(ARM_CXX) -mcpu=cortex-m3 -mthumb -nostartfiles --specs=nano.specs --specs=nosys.specs \
	  -Wl,--gc-sections -Wl,-e,edarm_reset -o $@.$$$$.tmp $^ -lm && mv $@.$$$$.tmp $@
$(BUILD)/arm/core/%.o: core/%.cpp $(GAINS) Makefile
	@mkdir -p $(dir $@)
	$(ARM_CXX) $(ARM_FLAGS) -c $< -o $@.$$$$.tmp && mv $@.$$$$.tmp $@
$(BUILD)/arm/arm_size_main.o: tests/arm_size_main.cpp $(GAINS) Makefile
	@mkdir -p $(dir $@)
	$(ARM_CXX) $(ARM_FLAGS) -c $< -o $@.$$$$.tmp && mv $@.$$$$.tmp $@

# ---- Due glue against the stand-in Arduino API (compile only)
glue: glue-host glue-arm
glue-host: $(GAINS)
	@mkdir -p $(BUILD)/glue-host
	$(CXX) $(HOST_STD) $(WARN) -I$(STUB_DIR) -Iedarm_due -Icore -x c++ -include Arduino.h -c edarm_due/edarm_due.ino -o $(BUILD)/glue-host/edarm_due.ino.o
	@for f in $(GLUE_SRCS); do \
	  echo "$(CXX) ... $$f"; \
	  $(CXX) $(HOST_STD) $(WARN) -I$(STUB_DIR) -Iedarm_due -Icore -c $$f -o $(BUILD)/glue-host/$$(basename $$f).o || exit 1; \
	done
	@echo "glue-host: Due glue compiles against $(STUB_DIR)/Arduino.h with $(CXX)"
glue-arm: $(GAINS)
	@mkdir -p $(BUILD)/glue-arm
	$(ARM_CXX) $(ARM_CFLAGS) -I$(STUB_DIR) -Iedarm_due -Icore -x c++ -include Arduino.h -c edarm_due/edarm_due.ino -o $(BUILD)/glue-arm/edarm_due.ino.o
	@for f in $(GLUE_SRCS); do \
	  echo "$(ARM_CXX) ... $$f"; \
	  $(ARM_CXX) $(ARM_CFLAGS) -I$(STUB_DIR) -Iedarm_due -Icore -c $$f -o $(BUILD)/glue-arm/$$(basename $$f).o || exit 1; \
	done
	@echo "glue-arm: Due glue compiles against $(STUB_DIR)/Arduino.h with $(ARM_CXX)"

# ---- full image link (glue + core + stand-in SAM core startup/libsam + newlib-nano)
IMAGE_DIR := $(BUILD)/image
IMAGE_ELF := $(IMAGE_DIR)/edarm_due.elf
IMAGE_OBJS := $(patsubst core/%.cpp,$(BUILD)/arm/core/%.o,$(CORE_SRCS)) \
              $(IMAGE_DIR)/edarm_due.ino.o $(patsubst edarm_due/%.cpp,$(IMAGE_DIR)/%.o,$(GLUE_SRCS)) \
              $(IMAGE_DIR)/sam_core.o
IMAGE_INC := -I$(STUB_DIR) -Iedarm_due -Icore
IMAGE_FLASH_MAX := 65536
IMAGE_RAM_MAX := 16384
# Heap, stdio, C++ exceptions, double-precision helpers: none may be linked (defined or referenced).
IMAGE_FORBIDDEN := $(FORBIDDEN_SYMBOLS)|_sbrk|_sbrk_r|[a-z_]*printf[a-z_]*|puts|_puts_r|fputs|_fputs_r|fwrite|_fwrite_r|__sfvwrite_r|__swsetup_r|__cxa_throw|__cxa_allocate_exception|__cxa_begin_catch|__gxx_personality_v0|_Unwind_[A-Za-z_]+
image: $(IMAGE_ELF)
	@$(ARM_SIZE) $<
	@$(MAKE) --no-print-directory image-sizecheck ELF=$<
	@$(MAKE) --no-print-directory image-symcheck ELF=$<
	@arm-none-eabi-objcopy -O binary $< $(IMAGE_DIR)/edarm_due.bin
	@echo "image: $(IMAGE_DIR)/edarm_due.bin (stand-in core: for size and symbol checks, not for flashing)"
image-sizecheck:
	@test -n "$(ELF)" || { echo "usage: make image-sizecheck ELF=file" >&2; exit 2; }
	@$(ARM_SIZE) -A $(ELF) | awk -v fmax=$(IMAGE_FLASH_MAX) -v rmax=$(IMAGE_RAM_MAX) \
	  '/^\.(text|ARM\.exidx|data)/ {f+=$$2} /^\.(data|bss)/ {r+=$$2} \
	  END {printf "image: flash %d bytes (limit %d), RAM %d bytes static (limit %d)\n", f, fmax, r, rmax; \
	       if (f > fmax || r > rmax) {print "image: FAIL: over the size limit" > "/dev/stderr"; exit 1}}'
image-symcheck:
	@test -n "$(ELF)" || { echo "usage: make image-symcheck ELF=file" >&2; exit 2; }
	@if $(ARM_NM) $(ELF) | grep -E ' [TtUWwDdBbRr] ($(IMAGE_FORBIDDEN))$$'; then \
	  echo "image: FAIL: heap, stdio, exceptions or double helpers in $(ELF) (symbols above)" >&2; exit 1; \
	else echo "image: no heap / stdio / exceptions / __aeabi_d* in $(ELF)"; fi
$(IMAGE_ELF): $(IMAGE_OBJS) tests/sam_image/sam3x8e.ld
	$(ARM_CXX) -mcpu=cortex-m3 -mthumb -nostartfiles --specs=nano.specs --specs=nosys.specs \
	  -Wl,--gc-sections -Ttests/sam_image/sam3x8e.ld -o $@.$$$$.tmp $(IMAGE_OBJS) -lm && mv $@.$$$$.tmp $@
$(IMAGE_DIR)/edarm_due.ino.o: edarm_due/edarm_due.ino $(GAINS) Makefile
	@mkdir -p $(dir $@)
	$(ARM_CXX) $(ARM_FLAGS) $(IMAGE_INC) -x c++ -include Arduino.h -c $< -o $@.$$$$.tmp && mv $@.$$$$.tmp $@
$(IMAGE_DIR)/%.o: edarm_due/%.cpp $(GAINS) Makefile
	@mkdir -p $(dir $@)
	$(ARM_CXX) $(ARM_FLAGS) $(IMAGE_INC) -c $< -o $@.$$$$.tmp && mv $@.$$$$.tmp $@
$(IMAGE_DIR)/sam_core.o: tests/sam_image/sam_core.cpp $(STUB_DIR)/wiring_digital.h $(GAINS) Makefile
	@mkdir -p $(dir $@)
	$(ARM_CXX) $(ARM_FLAGS) $(IMAGE_INC) -c $< -o $@.$$$$.tmp && mv $@.$$$$.tmp $@

# ---- the real firmware: arduino-cli with the pinned arduino:sam core (sketch.yaml)
ARDUINO_CLI ?= arduino-cli
DUE_OUT := $(BUILD)/due
due: $(GAINS)
	@command -v $(ARDUINO_CLI) >/dev/null 2>&1 || { \
	  echo "due: arduino-cli not found. Install it (https://arduino.github.io/arduino-cli/latest/installation/)," >&2; \
	  echo "     then: arduino-cli core install arduino:sam@1.6.12, and rerun make -C firmware due" >&2; exit 2; }
	$(ARDUINO_CLI) compile --profile due --warnings all --library core --output-dir $(DUE_OUT) edarm_due
	@# the same size limits and symbol check as the stand-in image, on the real core's ELF: a
	@# forbidden symbol listed here may come from the core itself (its operator new, Print);
	@# the list names each one so it can be traced
	@$(MAKE) --no-print-directory image-sizecheck ELF=$(DUE_OUT)/edarm_due.ino.elf
	@$(MAKE) --no-print-directory image-symcheck ELF=$(DUE_OUT)/edarm_due.ino.elf
	@echo "due: flash $(DUE_OUT)/edarm_due.ino.bin (bossac, or: arduino-cli upload --profile due -p PORT edarm_due)"

# ---- C++ unit tests
# The glue test runs the Due sketch on the host against the fake Arduino API.
GLUE_TEST_SRCS := tests/test_glue_host.cpp $(GLUE_SRCS) $(STUB_DIR)/arduino_fake.cpp
$(BUILD)/tests/test_glue_host: $(GLUE_TEST_SRCS) $(HOST_OBJS) $(wildcard edarm_due/*.h $(STUB_DIR)/*.h)
	@mkdir -p $(dir $@)
	$(CXX) $(HOST_STD) -Wall -Wextra -Werror $(CORE_DEFS) -O1 -g -I$(STUB_DIR) -Iedarm_due -Icore -Itests \
	  -o $@.$$$$.tmp $(GLUE_TEST_SRCS) $(HOST_OBJS) && mv $@.$$$$.tmp $@

tests: $(TEST_BINS)
	@fail=0; for t in $(TEST_BINS); do echo "== $$t"; (cd .. && firmware/$$t) || fail=1; done; \
	if [ $$fail -ne 0 ]; then echo "tests: FAILED" >&2; exit 1; fi; echo "tests: all passed"
$(BUILD)/tests/%: tests/%.cpp $(HOST_OBJS)
	@mkdir -p $(dir $@)
	$(CXX) $(TEST_FLAGS) -Icore -Itests -o $@.$$$$.tmp $< $(HOST_OBJS) && mv $@.$$$$.tmp $@

clean:
	rm -rf $(BUILD)

-include $(shell find $(BUILD) -name '*.d' 2>/dev/null)

# The Cortex-M3 compile flags, for the tests that cross-build their own images (one source: ARM_CFLAGS).
.PHONY: print-arm-cflags
print-arm-cflags:
	@echo $(ARM_CFLAGS)
