# libFuzzer + ASan + UBSan campaign on the real Protocol and Board (fuzz_protocol.cpp).
#   make -C firmware/fuzz            build build/fuzz_protocol
#   make -C firmware/fuzz run        long campaign: RUNS executions (default 10 M), one process
#                                    (one job on one core; the corpus grows in build/fuzz/corpus)
#   make -C firmware/fuzz smoke      short run (what tests/protocol/test_protocol_fuzz.py does)
# Needs clang with libFuzzer (Debian/Ubuntu: apt-get install clang).
CLANGXX  ?= clang++
RUNS     ?= 10000000
SEED     ?= 1
MAX_LEN  ?= 256
BUILD    := ../build/fuzz
CORE     := ../core
# Coverage (and comparison tracing) only where the fuzzer is to explore: the protocol and
# the harness. The board's control code runs under ASan + UBSan without it (tracing every
# float compare of six controllers per tick made each run 3x slower).
EXPLORE  := fuzz_protocol.cpp $(sort $(wildcard $(CORE)/protocol_*.cpp))
PLAIN    := $(filter-out $(CORE)/protocol_%.cpp,$(sort $(wildcard $(CORE)/*.cpp)))
SAN      := -fsanitize=address,undefined -fno-sanitize-recover=undefined
FLAGS    := -std=c++11 -fno-exceptions -fno-rtti -O2 -g -I$(CORE) -Wall -Wextra -Werror -Wno-unused-parameter
HEADERS  := $(wildcard $(CORE)/*.h) $(wildcard $(CORE)/generated/*.h) Makefile
EXPLORE_OBJS := $(patsubst %.cpp,$(BUILD)/explore/%.o,$(notdir $(EXPLORE)))
PLAIN_OBJS   := $(patsubst %.cpp,$(BUILD)/plain/%.o,$(notdir $(PLAIN)))
# Comparison tracing (trace-cmp) doubled the cost of a run; the structure-aware records
# (fuzz_protocol.cpp) already produce valid CRCs, seqs and commands, which is what it solves.
NO_CMP   := -fno-sanitize-coverage=trace-cmp
CORPUS   := $(BUILD)/corpus

.PHONY: all run smoke clean
all: $(BUILD)/fuzz_protocol

$(BUILD)/fuzz_protocol: $(EXPLORE_OBJS) $(PLAIN_OBJS)
	$(CLANGXX) -fsanitize=fuzzer,address,undefined $^ -o $@.tmp && mv $@.tmp $@
# The harness and its oracle: sanitizers, no coverage (their branches are not the target).
$(BUILD)/explore/fuzz_protocol.o: fuzz_protocol.cpp $(HEADERS)
	@mkdir -p $(dir $@)
	$(CLANGXX) $(FLAGS) $(SAN) -c $< -o $@
$(BUILD)/explore/%.o: $(CORE)/%.cpp $(HEADERS)
	@mkdir -p $(dir $@)
	$(CLANGXX) $(FLAGS) $(SAN) -fsanitize=fuzzer-no-link $(NO_CMP) -c $< -o $@
$(BUILD)/plain/%.o: $(CORE)/%.cpp $(HEADERS)
	@mkdir -p $(dir $@)
	$(CLANGXX) $(FLAGS) $(SAN) -c $< -o $@

# Every sanitizer report is fatal (halt_on_error), so "0 crashes" covers them and the oracle.
export ASAN_OPTIONS := halt_on_error=1:abort_on_error=1:detect_leaks=1
export UBSAN_OPTIONS := halt_on_error=1:print_stacktrace=1

run: $(BUILD)/fuzz_protocol
	@mkdir -p $(CORPUS)
	$(BUILD)/fuzz_protocol -runs=$(RUNS) -seed=$(SEED) -max_len=$(MAX_LEN) \
	  -dict=protocol.dict -print_final_stats=1 -artifact_prefix=$(BUILD)/ $(CORPUS)

# regressions/: inputs a campaign once failed on (each run once, before the random part).
smoke: $(BUILD)/fuzz_protocol
	$(BUILD)/fuzz_protocol regressions/*
	$(BUILD)/fuzz_protocol -runs=$(RUNS) -seed=$(SEED) -max_len=$(MAX_LEN) -dict=protocol.dict \
	  -print_final_stats=1 -artifact_prefix=$(BUILD)/

clean:
	rm -rf $(BUILD)
