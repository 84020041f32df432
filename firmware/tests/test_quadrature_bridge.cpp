// Quadrature decoder state table and the bridge command type (no shoot-through).
#include "bridge.h"
#include "quadrature.h"
#include "ring_buffer.h"
#include "tiny_test.h"

using namespace edarm;

namespace {
// Gray code sequence for forward motion: AB = 00, 01, 11, 10.
const bool kA[4] = {false, false, true, true};
const bool kB[4] = {false, true, true, false};
}   // namespace

TEST(quadrature_counts_both_directions) {
    QuadratureDecoder q;
    q.reset(false, false);
    for (int i = 1; i <= 400; ++i) q.update(kA[i % 4], kB[i % 4]);
    CHECK_EQ(q.count(), 400);
    for (int i = 399; i >= 0; --i) q.update(kA[i % 4], kB[i % 4]);
    CHECK_EQ(q.count(), 0);
    CHECK_EQ(q.illegalTotal(), 0);
}

TEST(quadrature_repeated_level_is_no_step) {
    QuadratureDecoder q;
    q.reset(false, true);
    q.update(false, true);   // an interrupt with no net change (bounce on the other pin)
    CHECK_EQ(q.count(), 0);
    CHECK_EQ(q.illegalTotal(), 0);
}

TEST(quadrature_double_transition_is_illegal) {
    QuadratureDecoder q;
    q.reset(false, false);
    q.update(true, true);   // both channels changed: a step was missed
    CHECK_EQ(q.illegalTotal(), 1);
    CHECK_EQ(q.count(), 0);
    q.update(false, false);
    CHECK_EQ(q.illegalTotal(), 2);
    // All four illegal pairs are detected.
    QuadratureDecoder r;
    for (int s = 0; s < 4; ++s) {
        r.reset(kA[s], kB[s]);
        r.update(kA[(s + 2) % 4], kB[(s + 2) % 4]);
    }
    CHECK_EQ(r.illegalTotal(), 4);
}

TEST(bridge_states_follow_l298_truth_table) {
    const L298Pins c = l298Pins(BridgeCommand::coast());
    CHECK_EQ(c.enable_duty, 0.0);   // all switches off
    const L298Pins b = l298Pins(BridgeCommand::brake());
    CHECK(b.in1 == b.in2);   // both low sides on
    CHECK_EQ(b.enable_duty, 1.0);
    CHECK(!b.in1);
    const L298Pins f = l298Pins(BridgeCommand::drive(0.25f));
    CHECK(f.in1 && !f.in2);
    CHECK_NEAR(f.enable_duty, 0.25, 1e-7);
    const L298Pins r = l298Pins(BridgeCommand::drive(-0.75f));
    CHECK(!r.in1 && r.in2);
    CHECK_NEAR(r.enable_duty, 0.75, 1e-7);
}

TEST(bridge_drive_is_bounded_and_nan_safe) {
    const float nan = __builtin_nanf("");
    const float inf = __builtin_inff();
    CHECK(BridgeCommand::drive(nan).mode() == BridgeMode::Coast);
    CHECK_EQ(BridgeCommand::drive(inf).duty(), 1.0);
    CHECK_EQ(BridgeCommand::drive(-inf).duty(), -1.0);
    CHECK_EQ(BridgeCommand::drive(3.0f).duty(), 1.0);
    CHECK_EQ(BridgeCommand().duty(), 0.0);
    CHECK(BridgeCommand().mode() == BridgeMode::Coast);
    // Every command maps to a duty within 0..1 on EN.
    for (int i = -200; i <= 200; ++i) {
        const L298Pins p = l298Pins(BridgeCommand::drive(i / 100.0f));
        CHECK(p.enable_duty >= 0.0f && p.enable_duty <= 1.0f);
        CHECK(p.in1 != p.in2);   // a driven bridge always has exactly one diagonal selected
    }
}

TEST(spsc_ring_wraps_and_refuses_when_full) {
    SpscRing<8> ring;
    CHECK_EQ(ring.capacity(), 7);
    uint8_t data[7] = {1, 2, 3, 4, 5, 6, 7};
    CHECK(ring.pushAll(data, 7));
    CHECK(!ring.push(8));
    CHECK(!ring.pushAll(data, 1));
    uint8_t out[7];
    CHECK_EQ(ring.popSome(out, 3), 3);
    CHECK_EQ(out[2], 3);
    CHECK(ring.pushAll(data, 3));   // wraps
    CHECK_EQ(ring.available(), 7);
    CHECK_EQ(ring.popSome(out, 7), 7);
    CHECK_EQ(out[3], 7);
    CHECK_EQ(out[6], 3);
    ring.push(9);
    ring.discard();
    CHECK_EQ(ring.available(), 0);
}

TEST_MAIN("quadrature_bridge")
