// Limit switches and the e-stop count a new level only after board.input_debounce_samples
// equal samples (gains::kInputDebounceSamples): shorter spikes near motor leads trip
// nothing; a real closing is seen exactly that many ticks after it happened.
#include "board_rig.h"
#include "tiny_test.h"

using namespace edarm;
using rig::Rig;

namespace {
const int kN = gains::kInputDebounceSamples;
const uint8_t kShoulder = 1;
}   // namespace

TEST(a_limit_switch_spike_shorter_than_the_debounce_trips_nothing) {
    Rig r;
    r.plant_drives_switches = false;
    r.step(20);
    for (int rep = 0; rep < 5; ++rep) {
        r.in.limit_switch[kShoulder] = true;   // N-1 samples closed, then open again
        r.step(kN - 1);
        r.in.limit_switch[kShoulder] = false;
        r.step(3);
    }
    CHECK_EQ(r.joint(kShoulder).faults, 0);
    CHECK((r.joint(kShoulder).flags & kFlagAtLimit) == 0);
}

TEST(a_real_closing_latches_after_exactly_n_samples) {
    Rig r;
    r.plant_drives_switches = false;
    r.step(20);
    r.in.limit_switch[kShoulder] = true;
    r.step(kN - 1);
    CHECK_EQ(r.joint(kShoulder).faults, 0);
    r.step();
    CHECK(r.joint(kShoulder).faults & kFaultLimitSwitch);
}

TEST(estop_spikes_are_ignored_a_held_press_latches_after_n_samples) {
    Rig r;
    r.step(5);
    r.in.estop_input = true;
    r.step(kN - 1);
    r.in.estop_input = false;
    r.step(5);
    CHECK((r.status().faults & kBoardFaultEStop) == 0);
    r.in.estop_input = true;
    r.step(kN - 1);
    CHECK((r.status().faults & kBoardFaultEStop) == 0);
    r.step();
    CHECK(r.status().faults & kBoardFaultEStop);
    for (int j = 0; j < gains::kJointCount; ++j) CHECK(r.out.bridge[j].mode() == BridgeMode::Brake);
}

TEST(a_switch_closed_at_power_up_counts_at_once_and_is_no_closing) {
    Rig r;
    r.plant_drives_switches = false;
    r.in.limit_switch[kShoulder] = true;
    r.step();
    CHECK(r.joint(kShoulder).flags & kFlagAtLimit);
    r.step(20);
    CHECK_EQ(r.joint(kShoulder).faults, 0);
}

TEST_MAIN("input_debounce")
