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
const int32_t kRate = 1000;   // ticks per second
}   // namespace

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
    const float from[kMaxJoints] = {100.0f, 50.0f, 0, 0, 0, 0};
    int32_t refs[kMaxJoints] = {100 << 8, 50 << 8, 0, 0, 0, 0};   // Q8
    int32_t vels[kMaxJoints] = {0};
    CHECK(p.push(entry(0x3, 4, 140, 50), from));   // joint 0: 100 -> 140 in 4 ticks
    CHECK(p.push(entry(0x1, 2, 160, 0), from));    // joint 0 only: 140 -> 160 in 2 ticks
    CHECK_EQ(p.tailTarget(0), 160.0);
    CHECK_EQ(p.streamingMask(), 0x3);
    const int32_t want0[6] = {110, 120, 130, 140, 150, 160};
    for (int k = 0; k < 6; ++k) {
        const uint8_t driven = p.step(refs, vels, kRate);
        CHECK(driven & 1u);
        CHECK_EQ(refs[0], want0[k] << 8);           // exact in Q8
        CHECK_EQ(refs[1], 50 << 8);                 // joint 1 queued to stay at 50
        if (k < 4) CHECK_EQ(vels[0], 10000 << 8);   // 40 counts in 4 ms
    }
    CHECK_EQ(p.applied(), 2);
    CHECK(p.idle());
    CHECK_EQ(vels[0], 0);   // ran dry: at rest on the last target
    CHECK_EQ(p.step(refs, vels, kRate), 0);
    CHECK_EQ(refs[0], 160 << 8);
    CHECK_EQ(p.streamingMask(), 0);
}

TEST(player_fractional_steps_land_on_the_target) {
    // 7 counts in 3 ticks: 2.333 per tick, within 1/256 count on the way, exact at the end.
    SetpointPlayer<4> p;
    const float from[kMaxJoints] = {0};
    int32_t refs[kMaxJoints] = {0};
    int32_t vels[kMaxJoints] = {0};
    CHECK(p.push(entry(0x1, 3, -7, 0), from));
    for (int k = 1; k <= 3; ++k) {
        p.step(refs, vels, kRate);
        const float want = -7.0f * static_cast<float>(k) / 3.0f;
        CHECK_NEAR(static_cast<float>(refs[0]) / 256.0f, want, 1.0f / 256.0f);
        if (k < 3) CHECK_NEAR(static_cast<float>(vels[0]) / 256.0f, -7000.0f / 3.0f, 0.01f);
    }
    CHECK_EQ(refs[0], -7 * 256);
}

TEST(player_clear_and_capacity) {
    SetpointPlayer<3> p;
    const float from[kMaxJoints] = {0};
    CHECK(p.push(entry(1, 10, 1, 0), from));
    CHECK(p.push(entry(1, 10, 2, 0), from));
    CHECK(p.push(entry(1, 10, 3, 0), from));
    CHECK(!p.push(entry(1, 10, 4, 0), from));
    CHECK_EQ(p.freeSlots(), 0);
    int32_t refs[kMaxJoints] = {0};
    int32_t vels[kMaxJoints] = {0};
    p.step(refs, vels, kRate);   // first entry starts: its slot is free
    CHECK_EQ(p.freeSlots(), 1);
    p.clear();
    CHECK(p.idle());
    CHECK_EQ(p.freeSlots(), 3);
    CHECK_EQ(p.step(refs, vels, kRate), 0);
}

TEST_MAIN("setpoint_queue")
