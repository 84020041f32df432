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

// HAL model: what DueHal::read / DueHal::write (firmware/edarm_due/due_hal.cpp) do each tick,
// access for access, on plain RAM "registers": the same pin tables (edarm_pins.h: encoder kind,
// shunt and switch pins, bridge pins and PWM channel), the same PinDescription lookups
// (port, mask, ADC channel), the two hardware quadrature decoders (TC_CV, TC_QISR) and the
// four pin-change decoders (count, illegal total), ADC_CDR, PIO_PDSR; out, per bridge, the
// L298 levels, the duty in PWM counts, CDTYUPD; on a change of direction the override
// (OSS / OSCUPD) and the two direction pins (PinDescription lookup, PIO_SODR / PIO_CODR).
// Kept no cheaper than the glue: change both together.
struct ModelPio {
    volatile uint32_t PDSR, OSR, SODR, CODR, PUER, PUDR;
};
struct ModelPin {   // the fields of the core's PinDescription the tick reads
    ModelPio *port;
    uint32_t mask;
    uint32_t adc_channel;
};
struct ModelTc {
    volatile uint32_t CV, QISR;
};
struct ModelPwmChannel {
    volatile uint32_t CMR, CDTY, CDTYUPD, CPRD, CPRDUPD, CCNT, DT, DTUPD;
};
struct ModelPwm {
    volatile uint32_t OSS, OSCUPD;
    ModelPwmChannel ch[8];
};
struct ModelDecoder {   // QuadratureDecoder's fields the tick reads
    volatile int32_t count;
    volatile uint16_t illegal_total;
};
enum { kQdecTc0 = 0, kQdecTc2 = 1, kPinChange = 2 };
const uint8_t kEncoderKind[edarm::kMaxJoints] = {kQdecTc0, kQdecTc2, kPinChange, kPinChange, kPinChange, kPinChange};
const uint8_t kShuntPin[edarm::kMaxJoints] = {54, 55, 56, 57, 58, 59};
const uint8_t kLimitPin[edarm::kMaxJoints] = {34, 36, 38, 40, 42, 43};
const uint8_t kEstopPin = 3;
struct ModelBridgePins {
    uint8_t in1, in2, enable, pwm_channel;
};
const ModelBridgePins kBridgePins[edarm::kMaxJoints] = {{22, 23, 35, 0}, {24, 25, 37, 1}, {26, 27, 39, 2},
                                                        {28, 29, 41, 3}, {30, 31, 44, 5}, {32, 33, 45, 6}};
ModelPio g_pio[4];
ModelPin g_pins[64];   // filled by bench_setup (the core's table is const flash data)
ModelTc g_tc[2];
ModelDecoder g_decoder[edarm::kMaxJoints];
uint16_t g_illegal_seen[edarm::kMaxJoints];
volatile uint32_t g_adc_cdr[16];
ModelPwm g_pwm;
const uint32_t kPwmPeriod = 4200;              // 84 MHz / 20 kHz
const uint32_t kAdcMicroampsPerCount = 1612;   // 3.3 V / 4095 / shunt, as due_hal.cpp
uint32_t g_pwm_period = kPwmPeriod;            // DueHal::pwm_period_ (a member, set in begin())
bool g_in1[edarm::kMaxJoints], g_in2[edarm::kMaxJoints];

inline bool fastRead(uint8_t pin) {
    const ModelPin &d = g_pins[pin];
    return (d.port->PDSR & d.mask) != 0;
}
// DueHal's setPin(): the bridge pins are outputs, set / cleared through PIO_SODR / PIO_CODR.
inline void setPin(uint8_t pin, bool high) {
    const ModelPin &d = g_pins[pin];
    if (high) d.port->SODR = d.mask;
    else d.port->CODR = d.mask;
}

void halRead(edarm::BoardInputs &in) {
    for (uint8_t j = 0; j < edarm::kMaxJoints; ++j) {
        if (kEncoderKind[j] == kPinChange) {
            in.encoder_count[j] = g_decoder[j].count;
            const uint16_t total = g_decoder[j].illegal_total;
            in.encoder_illegal[j] = static_cast<uint16_t>(total - g_illegal_seen[j]);
            g_illegal_seen[j] = total;
        } else {
            ModelTc &tc = g_tc[kEncoderKind[j] == kQdecTc0 ? 0 : 1];
            in.encoder_count[j] = static_cast<int32_t>(tc.CV);
            in.encoder_illegal[j] = (tc.QISR & 4u) ? 1 : 0;
        }
        const uint32_t raw = g_adc_cdr[g_pins[kShuntPin[j]].adc_channel] & 0xFFFu;
        in.current_ma[j] = static_cast<int32_t>((raw * kAdcMicroampsPerCount + 500u) / 1000u);
        in.limit_switch[j] = !fastRead(kLimitPin[j]);   // closed = low
    }
    in.estop_input = fastRead(kEstopPin);
    in.host_connected = true;
}

void halWrite(const edarm::BoardOutputs &out) {
    for (uint8_t j = 0; j < edarm::kMaxJoints; ++j) {
        const ModelBridgePins &p = kBridgePins[j];
        const edarm::L298Pins levels = edarm::l298Pins(out.bridge[j]);
        uint32_t duty = (levels.enable_duty_q16 * g_pwm_period + (edarm::kDutyFullQ16 >> 1)) >> 16;
        if (duty > g_pwm_period) duty = g_pwm_period;
        ModelPwmChannel &ch = g_pwm.ch[p.pwm_channel];
        const uint32_t en_bit = 1u << p.pwm_channel;
        if (levels.in1 != g_in1[j] || levels.in2 != g_in2[j]) {
            g_pwm.OSS = en_bit;
            setPin(p.in1, levels.in1);
            setPin(p.in2, levels.in2);
            g_in1[j] = levels.in1;
            g_in2[j] = levels.in2;
            ch.CDTYUPD = duty;
            g_pwm.OSCUPD = en_bit;
            continue;
        }
        ch.CDTYUPD = duty;
    }
}

// Where the plant's counts and switch levels land: the decoder of each joint's kind, the
// switch pin's PIO (one port here), the e-stop pin.
void modelSetEncoder(uint8_t j, int32_t count) {
    if (kEncoderKind[j] == kPinChange) g_decoder[j].count = count;
    else g_tc[kEncoderKind[j]].CV = static_cast<uint32_t>(count);
}
void modelSetSwitchClosed(uint8_t j, bool closed) {
    const ModelPin &d = g_pins[kLimitPin[j]];
    d.port->PDSR = closed ? (d.port->PDSR & ~d.mask) : (d.port->PDSR | d.mask);
}
void modelSetup() {
    for (uint8_t pin = 0; pin < 64; ++pin) {
        g_pins[pin].port = &g_pio[pin & 3u];
        g_pins[pin].mask = 1u << (pin & 31u);
        g_pins[pin].adc_channel = pin >= 54 ? 61u - pin : 0;   // A0 = AD7 .. (the Due's order)
    }
    for (uint8_t j = 0; j < edarm::kMaxJoints; ++j) {
        g_adc_cdr[g_pins[kShuntPin[j]].adc_channel] = 180;   // ~0.3 A
        modelSetSwitchClosed(j, false);
        g_pins[kBridgePins[j].in1].port->OSR |= g_pins[kBridgePins[j].in1].mask;   // outputs
        g_pins[kBridgePins[j].in2].port->OSR |= g_pins[kBridgePins[j].in2].mask;
    }
    const ModelPin &e = g_pins[kEstopPin];
    e.port->PDSR &= ~e.mask;   // e-stop contact closed (not pressed)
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
        modelSetEncoder(j, g_raw[j] + ((g_ticks & 1u) ? 1 : 0));
        modelSetSwitchClosed(j, g_raw[j] < 200);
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
    modelSetup();
    for (uint8_t j = 0; j < edarm::kMaxJoints; ++j) {
        g_raw[j] = 1000 + 100 * j;
        modelSetEncoder(j, g_raw[j]);
    }
    g_profile.plan(100.0f, 0.0f, 7100.0f, 1200.0f, 20000.0f);
}

// What the SysTick handler does: HAL read, Board::controlTick, HAL write.
// As edarm_runtime.cpp's sysTickHook: the cycle counter around it, the watchdog fed, the
// overrun check (DWT_CYCCNT, WDT_CR and SCB_ICSR as RAM words here).
volatile uint32_t g_dwt_cyccnt, g_wdt_cr, g_scb_icsr;
uint32_t g_cycles_per_tick = 84000;
BENCH_ENTRY void bench_tick(void) {
    const uint32_t start = g_dwt_cyccnt;
    edarm::BoardInputs in;
    edarm::BoardOutputs out;
    ++g_ticks;
    halRead(in);
    g_board->controlTick(in, out);
    halWrite(out);
    g_wdt_cr = 0xA5000001u;   // WDT_CR: KEY | WDRSTT
    const uint32_t used = g_dwt_cyccnt - start;
    if (used > g_cycles_per_tick || (g_scb_icsr & (1u << 26))) g_board->noteOverrun();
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
