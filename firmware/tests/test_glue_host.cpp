// Runs the Due glue (edarm_due/: sketch runtime + HAL) on the host against the fake Arduino
// API in arduino_stub/: watchdog setup, bridges coasting first, the safe pin-write order,
// nothing sent before a host opens the port, hello on connect, the byte pump, the e-stop
// input, encoder ISRs. It checks the glue's logic, not the SAM3X registers (docs/firmware.md).
#include <stdlib.h>
#include <string.h>

#include "arduino_fake.h"
#include "edarm_pins.h"
#include "edarm_runtime.h"
#include "generated/edarm_gains.h"
#include "tiny_test.h"

extern "C" int sysTickHook(void);

namespace {

using edarm::pins::kBridge;
using edarm::pins::kEncoder;

void pump(int ticks) {
    for (int t = 0; t < ticks; ++t) {
        sysTickHook();
        for (int i = 0; i < 40; ++i) edarm::runtimeLoop();
    }
}

void hostSends(const char *text) {
    const size_t n = strlen(text);
    memcpy(fake::usb_rx + fake::usb_rx_len, text, n);
    fake::usb_rx_len += n;
}

// Every IN1/IN2 write must happen while that bridge's EN duty is 0 (bridge coasting).
bool pinWritesOnlyWhileCoasting() {
    int duty[8];
    for (int c = 0; c < 8; ++c) duty[c] = 0;
    for (int i = 0; i < fake::log_len; ++i) {
        const fake::Event &e = fake::log[i];
        if (e.kind == fake::Event::Duty) {
            duty[e.a] = e.b;
            continue;
        }
        for (int j = 0; j < edarm::pins::kJoints; ++j)
            if ((e.a == kBridge[j].in1 || e.a == kBridge[j].in2) && duty[kBridge[j].pwm_channel] != 0) return false;
    }
    return true;
}

void boot() {
    fake::reset();
    watchdogSetup();
    edarm::runtimeSetup();
    fake::setInput(edarm::pins::kEstop, false);   // NC e-stop contact closed: not pressed
}

} // namespace

TEST(watchdog_is_enabled_not_disabled) {
    fake::reset();
    watchdogSetup();
    CHECK_EQ(fake::watchdog_timeout_ms, edarm::pins::kHardwareWatchdogMs);
}

TEST(setup_leaves_every_bridge_coasting_at_the_configured_pwm) {
    boot();
    const uint32_t period = SystemCoreClock / edarm::gains::kPwmFrequencyHz;
    for (int j = 0; j < edarm::pins::kJoints; ++j) {
        const int ch = kBridge[j].pwm_channel;
        CHECK(fake::pwm_enabled[ch]);
        CHECK_EQ(fake::pwm_period[ch], period);
        CHECK_EQ(fake::pwm_polarity[ch], PWM_CMR_CPOL);
        CHECK_EQ(fake::pwm_duty[ch], 0);
        CHECK_EQ(fake::pin_mode[kBridge[j].in1], OUTPUT);
        CHECK_EQ(fake::pin_level[kBridge[j].in1], 0);
        CHECK_EQ(fake::pin_level[kBridge[j].in2], 0);
        CHECK_EQ(fake::pin_mode[edarm::pins::kLimitSwitch[j]], INPUT_PULLUP);
        if (kEncoder[j].kind == edarm::pins::kPinChange) {
            CHECK(fake::isr[kEncoder[j].a] != 0);   // attached after pinMode()
            CHECK(fake::isr[kEncoder[j].b] != 0);
        }
    }
    // The first thing written to any bridge is duty 0 (before any direction pin).
    CHECK(fake::log_len > 0 && fake::log[0].kind == fake::Event::Duty && fake::log[0].b == 0);
    CHECK(pinWritesOnlyWhileCoasting());
}

TEST(nothing_is_sent_before_a_host_opens_the_port_then_hello_first) {
    boot();
    pump(200);
    CHECK_EQ(fake::usb_tx_len, 0);
    fake::dtr = true;
    pump(3);
    CHECK(strncmp(fake::usb_tx, "hello - ", 8) == 0);
    CHECK(strstr(fake::usb_tx, "boot=5EED1234") != 0);
    CHECK(strstr(fake::usb_tx, "reset=watchdog") != 0);
    CHECK_EQ(fake::watchdog_resets, 1 + 203);      // once at the end of setup, then once per completed tick
    // Port closed and reopened: the new host again sees hello first.
    fake::dtr = false;
    pump(20);
    fake::usb_tx_len = 0;
    fake::dtr = true;
    pump(3);
    CHECK(strncmp(fake::usb_tx, "hello - ", 8) == 0);
    CHECK_EQ(fake::interrupts_disabled, 0);
}

TEST(bytes_reach_the_protocol_and_encoder_isrs_count) {
    boot();
    fake::dtr = true;
    pump(3);
    // Four forward quadrature steps on the elbow (software decoder, pins 46/47).
    const int a = kEncoder[2].a, b = kEncoder[2].b;
    const bool seq_a[4] = {false, true, true, false};
    const bool seq_b[4] = {true, true, false, false};
    for (int i = 0; i < 4; ++i) {
        fake::setInput(a, seq_a[i]);
        fake::setInput(b, seq_b[i]);
        fake::isr[a]();
    }
    fake::usb_tx_len = 0;
    hostSends("status\n");
    pump(3);
    const char *elbow = strstr(fake::usb_tx, "elbow:");
    CHECK(elbow != 0);
    if (elbow) CHECK_EQ(atoi(elbow + 6), 4);
}

TEST(estop_input_brakes_every_bridge_in_a_safe_pin_order) {
    boot();
    fake::dtr = true;
    pump(5);
    fake::setInput(edarm::pins::kEstop, true);     // pressed (or wire broken)
    pump(2);
    const uint32_t period = SystemCoreClock / edarm::gains::kPwmFrequencyHz;
    for (int j = 0; j < edarm::pins::kJoints; ++j) {
        CHECK_EQ(fake::pin_level[kBridge[j].in1], 0);
        CHECK_EQ(fake::pin_level[kBridge[j].in2], 0);
        CHECK_EQ(fake::pwm_duty[kBridge[j].pwm_channel], period);   // EN high: both low sides on
    }
    CHECK(strstr(fake::usb_tx, "fault board ESTOP") != 0);
    CHECK(pinWritesOnlyWhileCoasting());
}

TEST_MAIN("glue_host")
