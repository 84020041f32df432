// Timed setpoint queue: ring bounds and wrap-around, the player's linear interpolation and
// timing (no sample repeated between segments), per-joint masks, running dry, clear.
#include "setpoint_queue.h"
#include "tiny_test.h"

using namespace edarm;

namespace {
TimedSetpoint entry(uint8_t mask, uint16_t ticks, int32_t t0, int32_t t1) {
    TimedSetpoint s;
    s.mask = mask;
    s.duration_ticks = ticks;
    for (int j = 0; j < kMaxJoints; ++j) s.target[j] = 0;
    s.target[0] = t0;
    s.target[1] = t1;
    return s;
}
const float kT = 0.001f;
} // namespace

TEST(ring_is_bounded_and_wraps) {
    SetpointRing<4> ring;
    TimedSetpoint s = entry(1, 1, 0, 0), out = entry(0, 1, -1, -1);
    for (int i = 0; i < 4; ++i) {
        s.target[0] = i;
        CHECK(ring.push(s));
    }
    CHECK(!ring.push(s));
    CHECK_EQ(ring.freeSlots(), 0);
    CHECK(ring.pop(out));
    CHECK_EQ(out.target[0], 0);
    s.target[0] = 4;
    CHECK(ring.push(s));   // wraps into the freed slot
    for (int i = 1; i <= 4; ++i) {
        CHECK(ring.pop(out));
        CHECK_EQ(out.target[0], i);
    }
    CHECK(!ring.pop(out));
}

TEST(player_interpolates_linearly_without_repeating_samples) {
    SetpointPlayer<8> p;
    float refs[kMaxJoints] = {100.0f, 50.0f, 0, 0, 0, 0};
    float vels[kMaxJoints] = {0};
    CHECK(p.push(entry(0x3, 4, 140, 50), refs));   // joint 0: 100 -> 140 in 4 ticks
    CHECK(p.push(entry(0x1, 2, 160, 0), refs));    // joint 0 only: 140 -> 160 in 2 ticks
    CHECK_EQ(p.tailTarget(0), 160.0);
    CHECK_EQ(p.streamingMask(), 0x3);
    const float want0[6] = {110, 120, 130, 140, 150, 160};
    for (int k = 0; k < 6; ++k) {
        const uint8_t driven = p.step(refs, vels, kT);
        CHECK(driven & 1u);
        CHECK_NEAR(refs[0], want0[k], 1e-4);
        CHECK_NEAR(refs[1], 50.0, 1e-6);           // joint 1 queued to stay at 50
        if (k < 4) CHECK_NEAR(vels[0], 10000.0, 1e-2);   // 40 counts in 4 ms
    }
    CHECK_EQ(p.applied(), 2);
    CHECK(p.idle());
    CHECK_EQ(vels[0], 0.0);                          // ran dry: at rest on the last target
    CHECK_EQ(p.step(refs, vels, kT), 0);
    CHECK_EQ(refs[0], 160.0);
    CHECK_EQ(p.streamingMask(), 0);
}

TEST(player_clear_and_capacity) {
    SetpointPlayer<3> p;
    float refs[kMaxJoints] = {0};
    CHECK(p.push(entry(1, 10, 1, 0), refs));
    CHECK(p.push(entry(1, 10, 2, 0), refs));
    CHECK(p.push(entry(1, 10, 3, 0), refs));
    CHECK(!p.push(entry(1, 10, 4, 0), refs));
    CHECK_EQ(p.freeSlots(), 0);
    float vels[kMaxJoints] = {0};
    p.step(refs, vels, kT);                          // first entry starts: its slot is free
    CHECK_EQ(p.freeSlots(), 1);
    p.clear();
    CHECK(p.idle());
    CHECK_EQ(p.freeSlots(), 3);
    CHECK_EQ(p.step(refs, vels, kT), 0);
}

TEST_MAIN("setpoint_queue")
