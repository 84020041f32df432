// Cortex-M3 entry points for the tick benchmark (tests/firmware/bench_firmware_tick_m3.py,
// run by `make bench`; Unicorn counts the instructions each call issues). Not firmware: a
// Board in static storage, the control interrupt (bench_tick) and the main loop's host link
// (bench_service) as on the Due, a model of the Due HAL's per-tick work (firmware/edarm_due/
// due_hal.cpp: 6 encoder counters, 6 ADC words scaled to amps, 6 switch pins, the e-stop pin
// in; 6 PWM duty registers and direction pins out) on plain RAM "registers", and a crude
// plant (each encoder follows its reference) so that motion, homing and streaming run.
#include <new>

#include "../core/board.h"
#include "../core/lspb.h"

namespace {
alignas(edarm::Board) unsigned char g_storage[sizeof(edarm::Board)];
edarm::Board *g_board = 0;
edarm::LspbProfile g_profile;

// HAL model: what due_hal.cpp reads and writes each tick, as volatile words.
volatile int32_t g_reg_encoder[edarm::kMaxJoints];
volatile uint32_t g_reg_adc[edarm::kMaxJoints];
volatile uint32_t g_reg_pins;   // bit j = limit switch j level, bit 7 = e-stop
volatile uint32_t g_reg_pwm_duty[edarm::kMaxJoints];
volatile uint32_t g_reg_dir_pins;
const uint32_t kPwmPeriod = 4200;              // 84 MHz / 20 kHz
const uint32_t kAdcMicroampsPerCount = 1612;   // 3.3 V / 4095 / shunt, as edarm_pins.h
uint8_t g_in1[edarm::kMaxJoints], g_in2[edarm::kMaxJoints];

void halRead(edarm::BoardInputs &in) {
    for (uint8_t j = 0; j < edarm::kMaxJoints; ++j) {
        in.encoder_count[j] = g_reg_encoder[j];
        in.encoder_illegal[j] = 0;
        in.current_ma[j] = static_cast<int32_t>(((g_reg_adc[j] & 0xFFFu) * kAdcMicroampsPerCount + 500u) / 1000u);
        in.limit_switch[j] = (g_reg_pins >> j) & 1u;
    }
    in.estop_input = (g_reg_pins >> 7) & 1u;
    in.host_connected = true;
}

void halWrite(const edarm::BoardOutputs &out) {
    for (uint8_t j = 0; j < edarm::kMaxJoints; ++j) {
        const edarm::BridgeCommand &c = out.bridge[j];
        const int32_t d = c.dutyQ16();
        const uint8_t in1 = c.mode() == edarm::BridgeMode::Brake || (c.mode() == edarm::BridgeMode::Drive && d >= 0);
        const uint8_t in2 = c.mode() == edarm::BridgeMode::Brake || (c.mode() == edarm::BridgeMode::Drive && d < 0);
        uint32_t duty = (static_cast<uint32_t>(d < 0 ? -d : d) * kPwmPeriod + 32768u) >> 16;
        if (duty > kPwmPeriod) duty = kPwmPeriod;
        if (in1 != g_in1[j] || in2 != g_in2[j]) {
            g_reg_pwm_duty[j] = 0;
            g_reg_dir_pins = (g_reg_dir_pins & ~(3u << (2 * j))) | (static_cast<uint32_t>(in1 | in2 << 1) << (2 * j));
            g_in1[j] = in1;
            g_in2[j] = in2;
        }
        g_reg_pwm_duty[j] = duty;
    }
}

// Plant: raw count follows the reference (at most 40 counts a tick), the switch closes below
// raw 200, and the low bit of the count toggles so the observer and supervisor see motion.
int32_t g_raw[edarm::kMaxJoints];
uint32_t g_ticks;
void plant() {
    for (uint8_t j = 0; j < edarm::gains::kJointCount; ++j) {
        int32_t err = static_cast<int32_t>(g_board->reference(j)) - g_board->position(j);
        if (err > 40) err = 40;
        if (err < -40) err = -40;
        g_raw[j] += err;
        g_reg_encoder[j] = g_raw[j] + ((g_ticks & 1u) ? 1 : 0);
        g_reg_pins = (g_reg_pins & ~(1u << j)) | (g_raw[j] < 200 ? 1u << j : 0u);
    }
}
}   // namespace

#define BENCH_ENTRY __attribute__((noinline, used))
extern "C" {
uint8_t bench_line[1024];
uint32_t bench_line_len;
uint8_t bench_tx[2048];   // what the last bench_between took out of the TX ring
uint32_t bench_tx_bytes;
uint32_t bench_homed_ticks;   // ticks bench_home_complete ran
volatile float bench_sink;

BENCH_ENTRY void bench_setup(void) {
    g_board = new (g_storage) edarm::Board(0x1234u, edarm::ResetCause::PowerOn);
    for (uint8_t j = 0; j < edarm::kMaxJoints; ++j) {
        g_raw[j] = 1000 + 100 * j;
        g_reg_encoder[j] = g_raw[j];
        g_reg_adc[j] = 180;   // ~0.3 A
    }
    g_reg_pins = 0;
    g_profile.plan(100.0f, 0.0f, 7100.0f, 1200.0f, 20000.0f);
}

// What the SysTick handler does: HAL read, Board::controlTick, HAL write.
BENCH_ENTRY void bench_tick(void) {
    edarm::BoardInputs in;
    edarm::BoardOutputs out;
    ++g_ticks;
    halRead(in);
    g_board->controlTick(in, out);
    halWrite(out);
}

// What loop() does besides moving bytes: the host link (one line at most, due telemetry).
BENCH_ENTRY void bench_service(void) { g_board->serviceHost(true); }

// Between ticks (not measured as tick cost): the plant moves, the main loop drains TX.
BENCH_ENTRY void bench_between(void) {
    plant();
    uint8_t b;
    uint32_t n = 0;
    while (g_board->txRing().pop(b)) {
        if (n < sizeof bench_tx) bench_tx[n] = b;
        ++n;
    }
    bench_tx_bytes = n;
}

// Queue host bytes into the RX ring (the next bench_tick parses them).
BENCH_ENTRY void bench_feed(void) { g_board->rxRing().pushSome(bench_line, bench_line_len); }

BENCH_ENTRY void bench_pd_all(void) {
    for (uint8_t j = 0; j < edarm::kMaxJoints; ++j) g_board->setController(j, edarm::ControllerKind::Pd);
}
BENCH_ENTRY void bench_adrc_all(void) {
    for (uint8_t j = 0; j < edarm::kMaxJoints; ++j) g_board->setController(j, edarm::ControllerKind::Adrc);
}
BENCH_ENTRY void bench_home_all(void) { g_board->home(0x3F); }

// Home every joint against the plant (run uncounted): afterwards moves are accepted.
BENCH_ENTRY void bench_home_complete(void) {
    g_board->home(0x3F);
    uint32_t t = 0;
    for (; t < 200000u; ++t) {
        g_board->hostActivity();   // a host that keeps talking (the watchdog would stop homing)
        bench_between();
        bench_tick();
        bench_service();
        bool all = true;
        edarm::BoardStatus st;
        g_board->status(st);
        for (uint8_t j = 0; j < edarm::gains::kJointCount; ++j)
            if (!(st.joint[j].flags & edarm::kFlagHomed) || (st.joint[j].flags & edarm::kFlagMoving)) all = false;
        if (all) break;
    }
    bench_homed_ticks = t;
}

// Run bench_run_ticks ticks against the plant, host active (uncounted settling).
uint32_t bench_run_ticks;
BENCH_ENTRY void bench_run(void) {
    for (uint32_t t = 0; t < bench_run_ticks; ++t) {
        g_board->hostActivity();
        bench_between();
        bench_tick();
        bench_service();
    }
}

// Six LSPB samples: what profiled motion adds to a tick on top of holding.
BENCH_ENTRY void bench_lspb_six(void) {
    float p, v;
    for (int j = 0; j < 6; ++j) {
        g_profile.sample(1.234f + 0.001f * static_cast<float>(j), p, v);
        bench_sink = p + v;
    }
}

BENCH_ENTRY void bench_entry(void) {   // keeps every entry point in the image
    bench_setup();
    bench_feed();
    bench_tick();
    bench_service();
    bench_between();
    bench_pd_all();
    bench_adrc_all();
    bench_home_all();
    bench_home_complete();
    bench_run();
    bench_lspb_six();
}
}
