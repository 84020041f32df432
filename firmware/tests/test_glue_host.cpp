// Runs the Due glue (edarm_due/: sketch runtime + HAL) on the host against the peripheral
// models in arduino_stub/ (double-buffered PWM duty, output override, PIO filters, QDEC
// filter, DWT by address, the CDC quirks of the real core). One test per hazard found in
// the glue on real silicon; several also show that the model catches the old, wrong way.
#include <stdlib.h>
#include <string.h>

#include "arduino_fake.h"
#include "due_hal.h"
#include "edarm_pins.h"
#include "edarm_runtime.h"
#include "generated/edarm_gains.h"
#include "tiny_test.h"

extern "C" int sysTickHook(void);
void initVariant();

namespace {

using edarm::pins::kBridge;
using edarm::pins::kEncoder;
using edarm::pins::kJoints;

uint32_t period() { return SystemCoreClock / edarm::gains::kPwmFrequencyHz; }

// One control tick = 20 PWM periods at 20 kHz; loop() runs many times in between.
void pump(int ticks) {
    for (int t = 0; t < ticks; ++t) {
        sysTickHook();
        fake::pwmPeriodEnd();
        for (int i = 0; i < 40; ++i) edarm::runtimeLoop();
    }
}

// Every IN1/IN2 change must happen while that bridge's EN is low for the whole current
// PWM period (override or duty 0 in effect, not merely requested).
bool directionChangesOnlyWhileCoasting() {
    for (int i = 0; i < fake::log_len; ++i) {
        const fake::Event &e = fake::log[i];
        if (e.kind != fake::Event::Pin) continue;
        for (int j = 0; j < kJoints; ++j)
            if ((e.a == kBridge[j].in1 || e.a == kBridge[j].in2) && (e.en_may_be_high & (1u << kBridge[j].pwm_channel)))
                return false;
    }
    return true;
}

void boot() {
    fake::reset();
    watchdogSetup();
    initVariant();
    edarm::runtimeSetup();
    fake::setInput(edarm::pins::kEstop, false);   // NC e-stop contact closed: not pressed
}

edarm::BoardOutputs allCoast() {
    edarm::BoardOutputs out;
    for (int j = 0; j < edarm::kMaxJoints; ++j) out.bridge[j] = edarm::BridgeCommand::coast();
    return out;
}

uint32_t statusField(const char *key) {
    fake::usb_tx_len = 0;
    fake::usb_tx[0] = 0;
    fake::hostSends("status\n");
    pump(3);
    const char *p = strstr(fake::usb_tx, key);
    return p ? static_cast<uint32_t>(strtoul(p + strlen(key), 0, 10)) : 0xFFFFFFFFu;
}

}   // namespace

// ---------------------------------------------------------------- 10. watchdog
TEST(watchdog_is_enabled_and_sized_for_the_rc_slow_clock) {
    fake::reset();
    watchdogSetup();
    CHECK_EQ(fake::watchdog_timeout_ms, edarm::pins::kHardwareWatchdogMs);
    // What the core programs (it assumes 32.768 kHz) and what the RC oscillator makes of it.
    const uint32_t wdv = fake::watchdog_timeout_ms * 256u / 1000u;
    CHECK_EQ(wdv, edarm::pins::kWatchdogWdv);
    const double min_ms = wdv * 128.0 / 44000.0 * 1000.0, max_ms = wdv * 128.0 / 20000.0 * 1000.0;
    CHECK(min_ms >= 20.0);    // >= 20 control ticks: never fires on a live board
    CHECK(max_ms <= 100.0);   // a hung tick leaves the bridges driven for at most 0.1 s
    CHECK(edarm::pins::kWatchdogMinUs / 1000 == static_cast<uint32_t>(min_ms));
    CHECK(edarm::pins::kWatchdogMaxUs / 1000 == static_cast<uint32_t>(max_ms));
}

// ---------------------------------------------------------------- 9. boot order
TEST(init_variant_opens_every_bridge_and_takes_d53_back_from_can) {
    fake::reset();
    CHECK(fake::isPeripheral(53, false));   // init() left D53 on CANTX1 (peripheral A)
    initVariant();
    for (int j = 0; j < kJoints; ++j) {
        CHECK(fake::isPioOutput(kBridge[j].enable) && !fake::outputLevel(kBridge[j].enable));
        CHECK(fake::isPioOutput(kBridge[j].in1) && !fake::outputLevel(kBridge[j].in1));
        CHECK(fake::isPioOutput(kBridge[j].in2) && !fake::outputLevel(kBridge[j].in2));
    }
    CHECK(!fake::isPeripheral(53, false) && !fake::isPioOutput(53));
}

TEST(en_is_muxed_only_to_a_configured_running_channel_holding_it_low) {
    boot();
    CHECK_EQ(fake::mux_len, kJoints);
    for (int i = 0; i < fake::mux_len; ++i) {
        const fake::MuxRecord &r = fake::mux[i];
        CHECK(r.channel_enabled);
        CHECK(!r.may_be_high);
        CHECK_EQ(r.cmr, PWM_CMR_CPOL | PWM_CMR_CPRE_MCK);
        CHECK_EQ(r.cprd, period());
    }
    for (int j = 0; j < kJoints; ++j) CHECK(fake::isPeripheral(kBridge[j].enable, true));
    CHECK(fake::isPioOutput(53) == false);
}

TEST(model_flags_en_muxed_before_its_channel_runs) {
    fake::reset();
    const PinDescription &en = g_APinDescription[kBridge[0].enable];
    PIO_Configure(en.pPort, PIO_PERIPH_B, en.ulPin, PIO_DEFAULT);   // the old order: mux first
    CHECK_EQ(fake::mux_len, 1);
    CHECK(!fake::mux[0].channel_enabled);
    CHECK_EQ(fake::mux[0].channel, kBridge[0].pwm_channel);
}

// ---------------------------------------------------------------- 2. PWM channel 0
TEST(every_channel_including_0_runs_at_mck_cpol1_enabled_by_one_write) {
    boot();
    for (int j = 0; j < kJoints; ++j) {
        const fake::PwmChannel &c = fake::pwm[kBridge[j].pwm_channel];
        CHECK(c.enabled);
        CHECK_EQ(c.cmr, PWM_CMR_CPOL | PWM_CMR_CPRE_MCK);   // channel 0 too: not MCK/2, not CPOL 0
        CHECK_EQ(c.cprd, period());
        CHECK_EQ(c.cdty, 0u);
        CHECK(!fake::enMayBeHigh(kBridge[j].enable, kBridge[j].pwm_channel));
    }
    CHECK_EQ(fake::pwm_enable_writes, 1);
    CHECK_EQ(fake::pwm_illegal_writes, 0);
    CHECK(fake::peripheralClockEnabled(ID_PWM));
}

TEST(model_shows_the_libsam_channel_0_rewrite) {
    fake::reset();
    PWMC_ConfigureChannel(PWM, 0, PWM_CMR_CPRE_MCK, 0, PWM_CMR_CPOL);
    PWMC_EnableChannel(PWM, 0);
    PWMC_ConfigureChannel(PWM, 1, PWM_CMR_CPRE_MCK, 0, PWM_CMR_CPOL);
    CHECK_EQ(fake::pwm[0].cmr, 1u);   // MCK/2, CPOL = 0: what the old glue got on the base bridge
}

// ---------------------------------------------------------------- 3. EN low before IN1/IN2
TEST(direction_changes_happen_under_the_override_never_under_the_old_duty) {
    boot();
    edarm::DueHal hal;
    hal.begin();
    fake::log_len = 0;
    const float duties[] = {0.6f, -0.6f, 0.3f, 0.0f, -1.0f, 1.0f};
    for (unsigned k = 0; k < sizeof duties / sizeof duties[0]; ++k) {
        edarm::BoardOutputs out = allCoast();
        for (int j = 0; j < kJoints; ++j) out.bridge[j] = edarm::BridgeCommand::drive(duties[k]);
        hal.write(out);
        // Until the period ends the bridge keeps coasting (override) ...
        for (int j = 0; j < kJoints; ++j)
            if (k > 0 && (duties[k] >= 0.0f) != (duties[k - 1] >= 0.0f))
                CHECK(!fake::pwmOutputMayBeHigh(kBridge[j].pwm_channel));
        fake::pwmPeriodEnd();
        // ... then drives with the new duty, override released.
        const uint32_t want =
            static_cast<uint32_t>((duties[k] < 0 ? -duties[k] : duties[k]) * static_cast<float>(period()) + 0.5f);
        for (int j = 0; j < kJoints; ++j) {
            CHECK_EQ(fake::pwm[kBridge[j].pwm_channel].cdty, want);
            CHECK((fake::pwm_os & (1u << kBridge[j].pwm_channel)) == 0);
            CHECK_EQ(fake::outputLevel(kBridge[j].in1), duties[k] >= 0.0f);
            CHECK_EQ(fake::outputLevel(kBridge[j].in2), duties[k] < 0.0f);
        }
    }
    CHECK(directionChangesOnlyWhileCoasting());
    // Brake: IN1 = IN2 = 0, EN high for the whole period; coast: EN low.
    edarm::BoardOutputs out = allCoast();
    out.bridge[0] = edarm::BridgeCommand::brake();
    hal.write(out);
    fake::pwmPeriodEnd();
    CHECK(fake::pwmOutputAlwaysHigh(kBridge[0].pwm_channel));
    CHECK(!fake::outputLevel(kBridge[0].in1) && !fake::outputLevel(kBridge[0].in2));
    CHECK(!fake::pwmOutputMayBeHigh(kBridge[1].pwm_channel));
    CHECK(directionChangesOnlyWhileCoasting());
}

TEST(model_catches_duty_zero_through_cdtyupd_then_in_change) {
    boot();
    edarm::DueHal hal;
    hal.begin();
    edarm::BoardOutputs out = allCoast();
    out.bridge[0] = edarm::BridgeCommand::drive(0.5f);
    hal.write(out);
    fake::pwmPeriodEnd();
    fake::log_len = 0;
    // The old sequence: "duty 0" on a running channel is only a CDTYUPD request.
    PWM->PWM_CH_NUM[kBridge[0].pwm_channel].PWM_CDTYUPD = 0;
    digitalWrite(kBridge[0].in1, LOW);
    digitalWrite(kBridge[0].in2, HIGH);
    CHECK(!directionChangesOnlyWhileCoasting());
}

// ---------------------------------------------------------------- 10. fault handlers
TEST(emergency_stop_opens_every_bridge_at_once) {
    boot();
    edarm::DueHal hal;
    hal.begin();
    edarm::BoardOutputs out = allCoast();
    for (int j = 0; j < kJoints; ++j) out.bridge[j] = edarm::BridgeCommand::drive(j % 2 ? 0.8f : -0.8f);
    hal.write(out);
    fake::pwmPeriodEnd();
    for (int j = 0; j < kJoints; ++j) CHECK(fake::pwmOutputMayBeHigh(kBridge[j].pwm_channel));
    edarm::DueHal::emergencyStop();       // what HardFault/MemManage/BusFault/UsageFault/NMI run first
    for (int j = 0; j < kJoints; ++j) {   // no period end needed
        CHECK(!fake::enMayBeHigh(kBridge[j].enable, kBridge[j].pwm_channel));
        CHECK(!fake::outputLevel(kBridge[j].in1) && !fake::outputLevel(kBridge[j].in2));
    }
    // The handlers exist in the glue (this links only if they are defined).
    void (*handlers[])(void) = {HardFault_Handler, MemManage_Handler, BusFault_Handler, UsageFault_Handler,
                                NMI_Handler};
    for (unsigned i = 0; i < sizeof handlers / sizeof handlers[0]; ++i) CHECK(handlers[i] != 0);
}

// ---------------------------------------------------------------- 5. QDEC filter
TEST(qdec_input_filter_is_on_and_drops_switching_spikes) {
    boot();
    const uint32_t want =
        TC_BMR_QDEN | TC_BMR_POSEN | TC_BMR_EDGPHA | TC_BMR_FILTER | TC_BMR_MAXFILT(edarm::pins::kQdecMaxFilt);
    CHECK_EQ(static_cast<uint32_t>(TC0->TC_BMR), want);
    CHECK_EQ(static_cast<uint32_t>(TC2->TC_BMR), want);
    CHECK(fake::peripheralClockEnabled(ID_TC0) && fake::peripheralClockEnabled(ID_TC6));
    edarm::DueHal hal;
    edarm::BoardInputs in;
    fake::qdecSpike(TC0, 500.0);   // 0.5 us common-mode spike from a bridge edge
    hal.read(in, true);
    CHECK_EQ(in.encoder_illegal[0], 0);
    fake::qdecSpike(TC0, 2000.0);   // a real simultaneous change is still reported
    hal.read(in, true);
    CHECK_EQ(in.encoder_illegal[0], 1);
    hal.read(in, true);   // QISR is read-clear
    CHECK_EQ(in.encoder_illegal[0], 0);
    // Without FILTER the old MAXFILT(1) did nothing: the spike raised QERR.
    TC0->TC_BMR = TC_BMR_QDEN | TC_BMR_POSEN | TC_BMR_EDGPHA | TC_BMR_MAXFILT(1);
    fake::qdecSpike(TC0, 500.0);
    hal.read(in, true);
    CHECK_EQ(in.encoder_illegal[0], 1);
}

// ---------------------------------------------------------------- 8. switch inputs
TEST(limit_switches_and_estop_have_pullups_and_the_pio_debounce_filter) {
    boot();
    int pins_to_check[kJoints + 1];
    for (int j = 0; j < kJoints; ++j) pins_to_check[j] = edarm::pins::kLimitSwitch[j];
    pins_to_check[kJoints] = edarm::pins::kEstop;
    for (int i = 0; i <= kJoints; ++i) {
        const int pin = pins_to_check[i];
        CHECK(fake::pullUpEnabled(pin));
        CHECK(fake::debounceEnabled(pin));
        CHECK_EQ(fake::slowClockDivider(pin), edarm::pins::kSwitchDebounceDiv);
        // Rejected at the fastest RC slow clock, passed at the slowest (docs/firmware.md).
        CHECK(!fake::pulsePassesDebounce(pin, 450.0, 44000.0));
        CHECK(fake::pulsePassesDebounce(pin, 2300.0, 20000.0));
    }
    // The encoder inputs are not debounced (that would eat counts).
    CHECK(!fake::debounceEnabled(kEncoder[2].a));
}

// ---------------------------------------------------------------- 11. priorities
TEST(encoder_interrupts_outrank_the_tick_which_outranks_usb) {
    boot();
    const uint32_t pio[4] = {NVIC_GetPriority(PIOA_IRQn), NVIC_GetPriority(PIOB_IRQn), NVIC_GetPriority(PIOC_IRQn),
                             NVIC_GetPriority(PIOD_IRQn)};
    const uint32_t tick = NVIC_GetPriority(SysTick_IRQn), usb = NVIC_GetPriority(UOTGHS_IRQn);
    for (int i = 0; i < 4; ++i) CHECK(pio[i] < tick && pio[i] < usb);   // lower number = more urgent
    CHECK(tick < usb);
    CHECK(usb < 16);
}

// ---------------------------------------------------------------- 1 + 7. DWT, overruns
TEST(dwt_cycle_counter_runs_and_long_ticks_count_as_overruns) {
    boot();
    CHECK(fake::dwtCounting());   // enabled by address + CoreDebug DEMCR.TRCENA
    fake::usb_line_dtr = true;
    pump(3);
    CHECK_EQ(statusField(" ovr="), 0u);
    fake::dwt_cycles_per_read = SystemCoreClock / edarm::gains::kSampleRateHz + 1000;   // one read per tick end
    sysTickHook();
    sysTickHook();
    fake::dwt_cycles_per_read = 0;
    CHECK_EQ(statusField(" ovr="), 2u);
    fake::setSysTickPending(true);   // the next SysTick already pending when the tick ends
    sysTickHook();
    fake::setSysTickPending(false);
    CHECK_EQ(statusField(" ovr="), 3u);
}

// ---------------------------------------------------------------- 6. SerialUSB
TEST(nothing_is_sent_before_a_host_opens_the_port_then_hello_first) {
    boot();
    pump(200);
    CHECK_EQ(fake::usb_tx_len, 0u);
    fake::usb_line_dtr = true;
    pump(3);
    CHECK(strncmp(fake::usb_tx, "hello - ", 8) == 0);
    CHECK(strstr(fake::usb_tx, "boot=5EED1234") != 0);
    CHECK(strstr(fake::usb_tx, "reset=watchdog") != 0);
    CHECK_EQ(fake::watchdog_resets, 1u + 203u);   // once at the end of setup, then once per completed tick
    fake::usb_line_dtr = false;
    pump(20);
    fake::usb_tx_len = 0;
    fake::usb_line_dtr = true;
    pump(3);
    CHECK(strncmp(fake::usb_tx, "hello - ", 8) == 0);
    CHECK_EQ(fake::interrupts_disabled, 0);
}

TEST(a_usb_bus_reset_is_a_disconnect_even_though_dtr_stays_set) {
    boot();
    fake::usb_line_dtr = true;
    pump(3);
    CHECK(strncmp(fake::usb_tx, "hello - ", 8) == 0);
    fake::usbBusReset();   // replug / host reset: DTR keeps its old value
    CHECK(SerialUSB.dtr());
    fake::hostSends("status\n");
    pump(5);
    fake::usb_tx_len = 0;
    fake::usb_tx[0] = 0;
    fake::usb_configured = true;   // enumerated again
    pump(3);
    CHECK(strncmp(fake::usb_tx, "hello - ", 8) == 0);   // a new host: hello first, nothing stale
}

TEST(a_host_that_stops_reading_never_blocks_loop) {
    boot();
    fake::usb_line_dtr = true;
    pump(3);
    CHECK_EQ(SerialUSB.availableForWrite(), 511);   // the core's constant: useless as a guard
    fake::usb_host_reading = false;                 // host stopped reading, port still open: both banks fill
    for (int i = 0; i < 50; ++i) fake::hostSends("status\n");
    pump(100);
    CHECK_EQ(fake::usb_blocking_writes, 0);
    const uint32_t fed = fake::watchdog_resets;
    pump(10);
    CHECK_EQ(fake::watchdog_resets, fed + 10);   // control keeps running
    fake::hostDrains();
    pump(5);
    CHECK(fake::usb_tx_len > 0);
}

TEST(bytes_reach_the_protocol_and_encoder_isrs_count) {
    boot();
    fake::usb_line_dtr = true;
    pump(3);
    // Four forward quadrature steps on the elbow (software decoder, pins 46/47).
    const int a = kEncoder[2].a, b = kEncoder[2].b;
    const bool seq_a[4] = {false, true, true, false};
    const bool seq_b[4] = {true, true, false, false};
    for (int i = 0; i < 4; ++i) {
        fake::setInput(a, seq_a[i]);
        fake::setInput(b, seq_b[i]);
        CHECK(fake::fireEdge(a));   // interrupt still enabled: attached after pinMode()
    }
    fake::usb_tx_len = 0;
    fake::hostSends("status\n");
    pump(3);
    const char *elbow = strstr(fake::usb_tx, "elbow:");
    CHECK(elbow != 0);
    if (elbow) CHECK_EQ(atoi(elbow + 6), 4);
}

TEST(estop_input_brakes_every_bridge_in_a_safe_pin_order) {
    boot();
    fake::usb_line_dtr = true;
    pump(5);
    fake::log_len = 0;
    fake::setInput(edarm::pins::kEstop, true);   // pressed (or wire broken)
    pump(edarm::gains::kInputDebounceSamples + 2);
    for (int j = 0; j < kJoints; ++j) {
        CHECK(!fake::outputLevel(kBridge[j].in1));
        CHECK(!fake::outputLevel(kBridge[j].in2));
        CHECK(fake::pwmOutputAlwaysHigh(kBridge[j].pwm_channel));   // EN high: both low sides on
    }
    CHECK(strstr(fake::usb_tx, "fault board ESTOP") != 0);
    CHECK(directionChangesOnlyWhileCoasting());
}

TEST_MAIN("glue_host")
