// Host models of the SAM3X peripherals and the Arduino SAM core 1.6.12 functions the glue
// uses (test-only). What each model does, and the source of the behaviour:
//  * PWM (SAM3X datasheet, PWM chapter): CMR/CPRD/CDTY take effect only while the channel is
//    disabled; on a running channel the duty goes through PWM_CDTYUPD and is applied at the
//    next period end (pwmPeriodEnd). PWM_ENA/DIS start/stop channels (PWM_SR). The output
//    override: PWM_OSS/OSC select override/waveform immediately, PWM_OSSUPD/OSCUPD at the next
//    period end; an overridden PWMH output shows PWM_OOV.OOVH. CPOL = 1: PWMH high for CDTY
//    counts of CPRD (left aligned); CPOL = 0 the opposite.
//  * libsam PWMC_* (pwmc.c): PWMC_ConfigureChannel writes PWM_CMR0 = 1 first; SetPeriod /
//    SetDutyCycle use CPRD/CDTY when disabled, the UPD registers when enabled.
//  * PIO: PER/PDR/OER/ODR/SODR/CODR/PUER/PUDR/ABSR/IER/IDR/IFER/IFDR/DIFSR/SCIFSR/SCDR as in
//    the datasheet; libsam PIO_Configure disables the pin interrupt (so pinMode detaches).
//    Debounce: pulses < (DIV+1) slow-clock periods are rejected, >= 2(DIV+1) pass.
//  * TC QDEC: TC_QISR is read-clear; a spike on both phases is filtered only with
//    TC_BMR.FILTER and a length below (MAXFILT+1)/MCK, otherwise it raises QERR.
//  * DWT (not in CMSIS V2.11): CYCCNT counts only with DEMCR.TRCENA and DWT_CTRL.CYCCNTENA.
//  * CDC: availableForWrite() = 511 always; write() only while lineState != 0 and the
//    device is configured, and it spins (here: counted) when no IN bank is free; dtr()
//    changes only by SET_CONTROL_LINE_STATE, so it survives a bus reset (configured() does not).
//  * Before setup(): init() has disabled every pull-up, muxed D53 (PB14) to CANTX1, set
//    SysTick to the lowest priority (15), and UDD_Init set the USB interrupt to priority 0;
//    the first attachInterrupt() sets PIOA..D to priority 0.
#include "arduino_fake.h"

#include <string.h>

SCB_Type stub_scb;
SysTick_Type stub_systick;
NVIC_Type stub_nvic;
CoreDebug_Type stub_coredebug;
Pwm stub_pwm;
Tc stub_tc0, stub_tc2;
Adc stub_adc;
Trng stub_trng;
Rstc stub_rstc;
Pio stub_pioa, stub_piob, stub_pioc, stub_piod;
Uotghs stub_uotghs;
uint32_t SystemCoreClock = 84000000u;
Serial_ SerialUSB;
USBDevice_ USBDevice;

namespace {

// Arduino Due pin -> port (0..3 = A..D) and bit, from the variant's pin table.
struct PinMap {
    uint8_t port, bit;
};
const PinMap kPinMap[fake::kPins] = {
    {0, 8},  {0, 9},  {1, 25}, {2, 28}, {2, 26}, {2, 25}, {2, 24}, {2, 23}, {2, 22}, {2, 21},   // 0-9
    {2, 29}, {3, 7},  {3, 8},  {1, 27}, {3, 4},  {3, 5},  {0, 13}, {0, 12}, {0, 11}, {0, 10},   // 10-19
    {1, 12}, {1, 13}, {1, 26}, {0, 14}, {0, 15}, {3, 0},  {3, 1},  {3, 2},  {3, 3},  {3, 6},    // 20-29
    {3, 9},  {0, 7},  {3, 10}, {2, 1},  {2, 2},  {2, 3},  {2, 4},  {2, 5},  {2, 6},  {2, 7},    // 30-39
    {2, 8},  {2, 9},  {0, 19}, {0, 20}, {2, 19}, {2, 18}, {2, 17}, {2, 16}, {2, 15}, {2, 14},   // 40-49
    {2, 13}, {2, 12}, {1, 21}, {1, 14}, {0, 16}, {0, 24}, {0, 23}, {0, 22}, {0, 6},  {0, 4},    // 50-59
    {0, 3},  {0, 2},  {1, 17}, {1, 18}, {1, 19}, {1, 20}, {1, 15}, {1, 16}, {0, 1},  {0, 0},    // 60-69
    {0, 17}, {0, 18}, {2, 30}, {0, 21}, {0, 25}, {0, 26}, {0, 27}, {0, 28}, {1, 23},            // 70-78
};
Pio *const kPorts[4] = {&stub_pioa, &stub_piob, &stub_pioc, &stub_piod};

struct PortModel {
    uint32_t psr, osr, odsr, pusr, absr, ifsr, ifdgsr, scdr, imr, owsr, external, floating_pullup_reads;
    void (*callback[32])(void);
};
PortModel g_port[4];

int pinOf(int port, int bitn) {
    for (int p = 0; p < fake::kPins; ++p)
        if (kPinMap[p].port == port && kPinMap[p].bit == bitn) return p;
    return -1;
}
int portIndex(const Pio *pio) {
    for (int i = 0; i < 4; ++i)
        if (pio == kPorts[i]) return i;
    return -1;
}

struct Qdec {
    uint32_t bmr, qisr;
    int32_t cv;
};
Qdec g_qdec[2];
int qdecIndex(const Tc *tc) { return tc == &stub_tc0 ? 0 : tc == &stub_tc2 ? 1 : -1; }

RwReg g_dwt_regs[2];
uint32_t g_pending_os_set, g_pending_os_clear;
uint64_t g_periph_clocks;
bool g_pio_irq_initialised;

template <typename T> bool inside(const void *p, const T &obj, uint32_t &offset) {
    const char *c = static_cast<const char *>(p);
    const char *base = reinterpret_cast<const char *>(&obj);
    if (c < base || c >= base + sizeof(T)) return false;
    offset = static_cast<uint32_t>(c - base);
    return true;
}

void logPin(int pin, bool level) {
    if (fake::log_len >= fake::kLogSize) return;
    fake::Event &e = fake::log[fake::log_len++];
    e.kind = fake::Event::Pin;
    e.a = pin;
    e.b = level ? 1 : 0;
    e.en_may_be_high = 0;
    for (int c = 0; c < 8; ++c)
        if (fake::pwmOutputMayBeHigh(c)) e.en_may_be_high = static_cast<uint8_t>(e.en_may_be_high | (1u << c));
}

// Output pin levels changed on a port: log each pin whose driven level changed.
void portOutputsChanged(int port, uint32_t before_levels, uint32_t before_outputs) {
    const PortModel &m = g_port[port];
    const uint32_t now_driven = m.osr & m.psr;
    const uint32_t was_driven = before_outputs;
    for (int b = 0; b < 32; ++b) {
        const uint32_t bit = 1u << b;
        const bool now_out = (now_driven & bit) != 0, was_out = (was_driven & bit) != 0;
        const bool now_level = (m.odsr & bit) != 0, was_level = (before_levels & bit) != 0;
        if (now_out && (!was_out || now_level != was_level)) {
            const int pin = pinOf(port, b);
            if (pin >= 0) logPin(pin, now_level);
        }
    }
}

// SAM3X PIOC peripheral B: PWMH outputs (datasheet pin multiplexing table).
int pwmhChannel(int port, int bitn) {
    if (port != 2) return -1;
    switch (bitn) {
    case 3: return 0;
    case 5: return 1;
    case 7: return 2;
    case 9: return 3;
    case 20: return 4;
    case 19: return 5;
    case 18: return 6;
    default: return -1;
    }
}

void recordMux(int port, uint32_t mask) {
    for (int b = 0; b < 32; ++b) {
        if (!(mask & (1u << b)) || !(g_port[port].absr & (1u << b))) continue;
        const int ch = pwmhChannel(port, b);
        if (ch < 0 || fake::mux_len >= 16) continue;
        fake::MuxRecord &r = fake::mux[fake::mux_len++];
        r.pin = pinOf(port, b);
        r.channel = ch;
        r.channel_enabled = fake::pwm[ch].enabled;
        r.may_be_high = fake::pwmOutputMayBeHigh(ch);
        r.cmr = fake::pwm[ch].cmr;
        r.cprd = fake::pwm[ch].cprd;
    }
}

void pioWrite(int port, uint32_t offset, uint32_t v) {
    PortModel &m = g_port[port];
    if (offset == 0x04) recordMux(port, v & m.psr);
    const uint32_t lv = m.odsr, out = m.osr & m.psr;
    switch (offset) {
    case 0x00: m.psr |= v; break;                                   // PER
    case 0x04: m.psr &= ~v; break;                                  // PDR
    case 0x10: m.osr |= v; break;                                   // OER
    case 0x14: m.osr &= ~v; break;                                  // ODR
    case 0x20: m.ifsr |= v; break;                                  // IFER
    case 0x24: m.ifsr &= ~v; break;                                 // IFDR
    case 0x30: m.odsr |= v; break;                                  // SODR
    case 0x34: m.odsr &= ~v; break;                                 // CODR
    case 0x38: m.odsr = (m.odsr & ~m.owsr) | (v & m.owsr); break;   // ODSR (OWSR bits only)
    case 0x40: m.imr |= v; break;                                   // IER
    case 0x44: m.imr &= ~v; break;                                  // IDR
    case 0x60: m.pusr &= ~v; break;                                 // PUDR
    case 0x64: m.pusr |= v; break;                                  // PUER
    case 0x70: m.absr = v; break;                                   // ABSR
    case 0x80: m.ifdgsr &= ~v; break;                               // SCIFSR: glitch (MCK) filter
    case 0x84: m.ifdgsr |= v; break;                                // DIFSR: debounce (slow clock) filter
    case 0x8C: m.scdr = v & 0x3fffu; break;                         // SCDR
    case 0xA0: m.owsr |= v; break;                                  // OWER
    case 0xA4: m.owsr &= ~v; break;                                 // OWDR
    default: break;
    }
    portOutputsChanged(port, lv, out);
}

uint32_t pioRead(int port, uint32_t offset) {
    const PortModel &m = g_port[port];
    switch (offset) {
    case 0x08: return m.psr;
    case 0x18: return m.osr;
    case 0x28: return m.ifsr;
    case 0x38: return m.odsr;
    case 0x3C: {   // PDSR: driven outputs read back their level, inputs the outside world
        const uint32_t driven = m.osr & m.psr;
        return (m.odsr & driven) | (m.external & ~driven);
    }
    case 0x48: return m.imr;
    case 0x68: return m.pusr;
    case 0x70: return m.absr;
    case 0x88: return m.ifdgsr;
    case 0x8C: return m.scdr;
    case 0xA8: return m.owsr;
    default: return 0;
    }
}

void pwmWrite(uint32_t offset, uint32_t v) {
    if (offset >= 0x200 && offset < 0x300) {
        const int ch = static_cast<int>((offset - 0x200) / 0x20);
        fake::PwmChannel &c = fake::pwm[ch];
        switch ((offset - 0x200) % 0x20) {
        case 0x00: c.cmr = v; break;   // takes effect even on a running channel (the PWMC_ConfigureChannel bug)
        case 0x04:
            if (c.enabled) ++fake::pwm_illegal_writes;
            else c.cdty = v;
            break;
        case 0x08:
            c.cdtyupd = v;
            c.cdtyupd_pending = true;
            break;
        case 0x0C:
            if (c.enabled) ++fake::pwm_illegal_writes;
            else c.cprd = v;
            break;
        default: break;
        }
        return;
    }
    switch (offset) {
    case 0x04: {   // ENA
        bool any = false;
        for (int c = 0; c < 8; ++c)
            if ((v & (1u << c)) && !fake::pwm[c].enabled) {
                fake::pwm[c].enabled = true;
                any = true;
            }
        if (any) ++fake::pwm_enable_writes;
        break;
    }
    case 0x08:   // DIS (effective at the period end; the model stops at once)
        for (int c = 0; c < 8; ++c)
            if (v & (1u << c)) fake::pwm[c].enabled = false;
        break;
    case 0x44: fake::pwm_oov = v; break;
    case 0x48: fake::pwm_os = v; break;
    case 0x4C: fake::pwm_os |= v; break;         // OSS: override now
    case 0x50: fake::pwm_os &= ~v; break;        // OSC: waveform now
    case 0x54: g_pending_os_set |= v; break;     // OSSUPD: at the period end
    case 0x58: g_pending_os_clear |= v; break;   // OSCUPD: at the period end
    default: break;
    }
}

uint32_t pwmRead(uint32_t offset) {
    if (offset >= 0x200 && offset < 0x300) {
        const fake::PwmChannel &c = fake::pwm[(offset - 0x200) / 0x20];
        switch ((offset - 0x200) % 0x20) {
        case 0x00: return c.cmr;
        case 0x04: return c.cdty;
        case 0x08: return c.cdtyupd;
        case 0x0C: return c.cprd;
        default: return 0;
        }
    }
    if (offset == 0x0C) {   // SR
        uint32_t sr = 0;
        for (int c = 0; c < 8; ++c)
            if (fake::pwm[c].enabled) sr |= 1u << c;
        return sr;
    }
    if (offset == 0x44) return fake::pwm_oov;
    if (offset == 0x48) return fake::pwm_os;
    return 0;
}

bool pinMuxed(int pin, bool periph_b) {
    const PortModel &m = g_port[kPinMap[pin].port];
    const uint32_t bit = 1u << kPinMap[pin].bit;
    if (m.psr & bit) return false;
    return ((m.absr & bit) != 0) == periph_b;
}

}   // namespace

// ------------------------------------------------------------------ register hooks
extern "C" uint32_t stub_register_read(const StubReg *reg) {
    uint32_t off;
    for (int p = 0; p < 4; ++p)
        if (inside(reg, *kPorts[p], off)) return pioRead(p, off);
    if (inside(reg, stub_pwm, off)) return pwmRead(off);
    for (int t = 0; t < 2; ++t) {
        if (!inside(reg, t == 0 ? stub_tc0 : stub_tc2, off)) continue;
        Qdec &q = g_qdec[t];
        if (off == 0xC4) return q.bmr;
        // TC_QISR is read-clear
        if (off == 0xD4) {
            const uint32_t v = q.qisr;
            q.qisr = 0;
            return v;
        }
        if (off == 0x10) return static_cast<uint32_t>(q.cv);   // channel 0 CV
        return reg->raw;
    }
    if (reg == &g_dwt_regs[1]) {
        if ((stub_coredebug.DEMCR.raw & CoreDebug_DEMCR_TRCENA_Msk) && (g_dwt_regs[0].raw & 1u))
            g_dwt_regs[1].raw += fake::dwt_cycles_per_read;
        return g_dwt_regs[1].raw;
    }
    if (inside(reg, stub_uotghs, off) && off == 0x130 + 4 * CDC_TX)
        return fake::usb_free_banks > 0 ? UOTGHS_DEVEPTISR_TXINI : 0;
    return reg->raw;
}

extern "C" void stub_register_write(StubReg *reg, uint32_t value) {
    uint32_t off;
    for (int p = 0; p < 4; ++p)
        if (inside(reg, *kPorts[p], off)) {
            pioWrite(p, off, value);
            return;
        }
    if (inside(reg, stub_pwm, off)) {
        pwmWrite(off, value);
        return;
    }
    if (inside(reg, stub_tc0, off)) {
        if (off == 0xC4) g_qdec[0].bmr = value;
        reg->raw = value;
        return;
    }
    if (inside(reg, stub_tc2, off)) {
        if (off == 0xC4) g_qdec[1].bmr = value;
        reg->raw = value;
        return;
    }
    reg->raw = value;
}

extern "C" RwReg *stub_core_register(uint32_t address) {
    if (address == 0xE0001000u) return &g_dwt_regs[0];
    if (address == 0xE0001004u) return &g_dwt_regs[1];
    static RwReg unmapped;   // any other address: a test fails on the value it reads
    unmapped.raw = 0xDEADBEEFu;
    return &unmapped;
}

// ------------------------------------------------------------------ fake API
namespace fake {
MuxRecord mux[16];
int mux_len = 0;
Event log[kLogSize];
int log_len = 0;
PwmChannel pwm[8];
uint32_t pwm_os = 0, pwm_oov = 0;
int pwm_enable_writes = 0, pwm_illegal_writes = 0;
uint32_t dwt_cycles_per_read = 0;
uint32_t watchdog_timeout_ms = 0, watchdog_resets = 0;
int interrupts_disabled = 0;
bool usb_line_dtr = false, usb_configured = false;
int usb_free_banks = 2, usb_blocking_writes = 0;
bool usb_host_reading = true;
uint8_t usb_rx[4096];
size_t usb_rx_len = 0, usb_rx_pos = 0;
char usb_tx[65536];
size_t usb_tx_len = 0;

void reset() {
    log_len = 0;
    mux_len = 0;
    memset(g_port, 0, sizeof g_port);
    for (int p = 0; p < 4; ++p) {
        g_port[p].psr = 0xFFFFFFFFu;   // every pin a PIO input after reset
        memset(kPorts[p], 0, sizeof(Pio));
    }
    // init(): pull-ups off on every pin; UART/USART/CAN/USB pins muxed to their peripheral.
    const int muxed_a[] = {0, 1, 16, 17, 18, 19, 68, 69, 53, 66};
    for (unsigned i = 0; i < sizeof muxed_a / sizeof muxed_a[0]; ++i)
        g_port[kPinMap[muxed_a[i]].port].psr &= ~(1u << kPinMap[muxed_a[i]].bit);   // ABSR bit 0 = A
    const int muxed_b[] = {14, 15};
    for (unsigned i = 0; i < sizeof muxed_b / sizeof muxed_b[0]; ++i) {
        g_port[kPinMap[muxed_b[i]].port].psr &= ~(1u << kPinMap[muxed_b[i]].bit);
        g_port[kPinMap[muxed_b[i]].port].absr |= 1u << kPinMap[muxed_b[i]].bit;
    }
    memset(pwm, 0, sizeof pwm);
    memset(&stub_pwm, 0, sizeof stub_pwm);
    pwm_os = pwm_oov = 0;
    g_pending_os_set = g_pending_os_clear = 0;
    pwm_enable_writes = pwm_illegal_writes = 0;
    memset(g_qdec, 0, sizeof g_qdec);
    memset(&stub_tc0, 0, sizeof stub_tc0);
    memset(&stub_tc2, 0, sizeof stub_tc2);
    memset(&stub_nvic, 0, sizeof stub_nvic);
    memset(&stub_scb, 0, sizeof stub_scb);
    memset(&stub_coredebug, 0, sizeof stub_coredebug);
    memset(g_dwt_regs, 0, sizeof g_dwt_regs);
    NVIC_SetPriority(SysTick_IRQn, 15);   // SysTick_Config: lowest priority
    NVIC_SetPriority(UOTGHS_IRQn, 0);     // UDD_Init (static constructor of USBDevice)
    g_pio_irq_initialised = false;
    g_periph_clocks = 0;
    dwt_cycles_per_read = 0;
    watchdog_timeout_ms = 0;
    watchdog_resets = 0;
    interrupts_disabled = 0;
    usb_line_dtr = false;
    usb_configured = true;   // enumerated before setup() in the normal case
    usb_free_banks = 2;
    usb_host_reading = true;
    usb_blocking_writes = 0;
    usb_rx_len = usb_rx_pos = 0;
    usb_tx_len = 0;
    usb_tx[0] = 0;
    stub_trng.TRNG_ISR.raw = TRNG_ISR_DATRDY;
    stub_trng.TRNG_ODATA.raw = 0x5EED1234u;
    stub_rstc.RSTC_SR.raw = 2u << RSTC_SR_RSTTYP_Pos;   // watchdog reset
}
void initVariantDone() {}

void setInput(int pin, bool high) {
    PortModel &m = g_port[kPinMap[pin].port];
    const uint32_t bit = 1u << kPinMap[pin].bit;
    m.external = high ? (m.external | bit) : (m.external & ~bit);
}
bool outputLevel(int pin) { return (g_port[kPinMap[pin].port].odsr >> kPinMap[pin].bit) & 1u; }
bool isPioOutput(int pin) {
    const PortModel &m = g_port[kPinMap[pin].port];
    const uint32_t bit = 1u << kPinMap[pin].bit;
    return (m.psr & bit) && (m.osr & bit);
}
bool isPeripheral(int pin, bool periph_b) { return pinMuxed(pin, periph_b); }
bool pullUpEnabled(int pin) { return (g_port[kPinMap[pin].port].pusr >> kPinMap[pin].bit) & 1u; }
bool debounceEnabled(int pin) {
    const PortModel &m = g_port[kPinMap[pin].port];
    const uint32_t bit = 1u << kPinMap[pin].bit;
    return (m.ifsr & bit) && (m.ifdgsr & bit);
}
uint32_t slowClockDivider(int pin) { return g_port[kPinMap[pin].port].scdr; }
bool interruptEnabled(int pin) { return (g_port[kPinMap[pin].port].imr >> kPinMap[pin].bit) & 1u; }
void (*isr(int pin))(void) { return g_port[kPinMap[pin].port].callback[kPinMap[pin].bit]; }
bool fireEdge(int pin) {
    const PortModel &m = g_port[kPinMap[pin].port];
    const int b = kPinMap[pin].bit;
    if (!((m.imr >> b) & 1u) || !m.callback[b]) return false;
    m.callback[b]();
    return true;
}
bool pulsePassesDebounce(int pin, double pulse_us, double slck_hz) {
    if (!debounceEnabled(pin)) return true;
    const double div_plus_1 = static_cast<double>(slowClockDivider(pin)) + 1.0;
    const double rejected_below_us = div_plus_1 / slck_hz * 1e6;   // half a divided slow-clock period
    return pulse_us >= rejected_below_us;   // between half and one period the chip may pass it: count as passed
}

void pwmPeriodEnd() {
    for (int c = 0; c < 8; ++c) {
        PwmChannel &ch = pwm[c];
        if (ch.enabled && ch.cdtyupd_pending) {
            ch.cdty = ch.cdtyupd;
            ch.cdtyupd_pending = false;
        }
    }
    pwm_os |= g_pending_os_set;
    pwm_os &= ~g_pending_os_clear;
    g_pending_os_set = g_pending_os_clear = 0;
}
bool pwmOutputMayBeHigh(int c) {
    if (pwm_os & (1u << c)) return (pwm_oov >> c) & 1u;
    const PwmChannel &ch = pwm[c];
    if (!ch.enabled) return false;   // a disabled channel's output idles at its inactive level
    const bool cpol = (ch.cmr & PWM_CMR_CPOL) != 0;
    return cpol ? ch.cdty > 0 : ch.cdty < ch.cprd;
}
bool pwmOutputAlwaysHigh(int c) {
    if (pwm_os & (1u << c)) return (pwm_oov >> c) & 1u;
    const PwmChannel &ch = pwm[c];
    if (!ch.enabled) return false;
    const bool cpol = (ch.cmr & PWM_CMR_CPOL) != 0;
    return cpol ? ch.cdty >= ch.cprd : ch.cdty == 0;
}
bool enMayBeHigh(int en_pin, int channel) {
    if (isPeripheral(en_pin, true)) return pwmOutputMayBeHigh(channel);
    if (isPioOutput(en_pin)) return outputLevel(en_pin);
    return pullUpEnabled(en_pin);   // floating input: only the pull-up (or the board's pull-down) decides
}

void setQdecCount(Tc *tc, int32_t count) { g_qdec[qdecIndex(tc)].cv = count; }
void qdecSpike(Tc *tc, double pulse_ns) {
    Qdec &q = g_qdec[qdecIndex(tc)];
    const double maxfilt = static_cast<double>((q.bmr & TC_BMR_MAXFILT_Msk) >> TC_BMR_MAXFILT_Pos);
    const double filter_ns = (maxfilt + 1.0) / static_cast<double>(SystemCoreClock) * 1e9;
    const bool filtered = (q.bmr & TC_BMR_FILTER) && pulse_ns < filter_ns;
    if (!filtered) q.qisr |= TC_QISR_QERR;
}

bool dwtCounting() { return (stub_coredebug.DEMCR.raw & CoreDebug_DEMCR_TRCENA_Msk) && (g_dwt_regs[0].raw & 1u); }
void setSysTickPending(bool pending) {
    stub_scb.ICSR.raw =
        pending ? (stub_scb.ICSR.raw | SCB_ICSR_PENDSTSET_Msk) : (stub_scb.ICSR.raw & ~SCB_ICSR_PENDSTSET_Msk);
}
bool peripheralClockEnabled(uint32_t id) { return (g_periph_clocks >> id) & 1u; }

void usbBusReset() { usb_configured = false; }
void hostSends(const char *text) {
    const size_t n = strlen(text);
    memcpy(usb_rx + usb_rx_len, text, n);
    usb_rx_len += n;
}
void hostDrains() {
    usb_free_banks = 2;
    usb_host_reading = true;
}
}   // namespace fake

// ------------------------------------------------------------------ CMSIS / libsam / Arduino API
extern "C" {
void __disable_irq(void) { ++fake::interrupts_disabled; }
void __enable_irq(void) { --fake::interrupts_disabled; }

uint32_t pmc_enable_periph_clk(uint32_t id) {
    g_periph_clocks |= static_cast<uint64_t>(1) << id;
    return 0;
}

uint32_t PIO_Configure(Pio *pio, const EPioType type, const uint32_t mask, const uint32_t attribute) {
    const int p = portIndex(pio);
    if (p < 0) return 0;
    pio->PIO_IDR = mask;   // every configuration disables the pin interrupt (libsam)
    switch (type) {
    case PIO_PERIPH_A:
    case PIO_PERIPH_B:
        pio->PIO_ABSR = type == PIO_PERIPH_B ? (pio->PIO_ABSR | mask) : (pio->PIO_ABSR & ~mask);
        pio->PIO_PDR = mask;
        if (attribute & PIO_PULLUP) pio->PIO_PUER = mask;
        else pio->PIO_PUDR = mask;
        return 1;
    case PIO_INPUT:
        if (attribute & PIO_PULLUP) pio->PIO_PUER = mask;
        else pio->PIO_PUDR = mask;
        pio->PIO_IFDR = mask;   // PIO_SetInput: no PIO_DEGLITCH/PIO_DEBOUNCE attribute => filter off
        pio->PIO_ODR = mask;
        pio->PIO_PER = mask;
        return 1;
    case PIO_OUTPUT_0:
    case PIO_OUTPUT_1:
        if (attribute & PIO_PULLUP) pio->PIO_PUER = mask;
        else pio->PIO_PUDR = mask;
        if (type == PIO_OUTPUT_1) pio->PIO_SODR = mask;
        else pio->PIO_CODR = mask;
        pio->PIO_OER = mask;
        pio->PIO_PER = mask;
        return 1;
    default: return 0;
    }
}

void PWMC_ConfigureChannel(Pwm *pwm, uint32_t ch, uint32_t prescaler, uint32_t alignment, uint32_t polarity) {
    pwm->PWM_CH_NUM[0].PWM_CMR = 1;   // what libsam really does, whatever channel is asked for
    if (pwm->PWM_SR & (1u << ch)) pwm->PWM_DIS = 1u << ch;
    pwm->PWM_CH_NUM[ch].PWM_CMR = prescaler | alignment | polarity;
}
void PWMC_SetPeriod(Pwm *pwm, uint32_t ch, uint16_t period) {
    if ((pwm->PWM_SR & (1u << ch)) == 0) pwm->PWM_CH_NUM[ch].PWM_CPRD = period;
    else pwm->PWM_CH_NUM[ch].PWM_CPRDUPD = period;
}
void PWMC_SetDutyCycle(Pwm *pwm, uint32_t ch, uint16_t duty) {
    if ((pwm->PWM_SR & (1u << ch)) == 0) pwm->PWM_CH_NUM[ch].PWM_CDTY = duty;
    else pwm->PWM_CH_NUM[ch].PWM_CDTYUPD = duty;
}
void PWMC_EnableChannel(Pwm *pwm, uint32_t ch) { pwm->PWM_ENA = 1u << ch; }

uint32_t adc_init(Adc *, const uint32_t, const uint32_t, const uint8_t) { return 0; }
void adc_configure_timing(Adc *, const uint8_t, const enum adc_settling_time_t, const uint8_t) {}
void adc_configure_trigger(Adc *, const enum adc_trigger_t, const uint8_t) {}
void adc_enable_channel(Adc *adc, const enum adc_channel_num_t ch) { adc->ADC_CHER = 1u << ch; }
void adc_start(Adc *) {}

#include "wiring_digital.h"   // pinMode, digitalWrite, digitalRead
void attachInterrupt(uint32_t pin, void (*callback)(void), uint32_t) {
    if (!g_pio_irq_initialised) {
        NVIC_SetPriority(PIOA_IRQn, 0);
        NVIC_SetPriority(PIOB_IRQn, 0);
        NVIC_SetPriority(PIOC_IRQn, 0);
        NVIC_SetPriority(PIOD_IRQn, 0);
        g_pio_irq_initialised = true;
    }
    const PinDescription &d = g_APinDescription[pin];
    g_port[portIndex(d.pPort)].callback[kPinMap[pin].bit] = callback;
    d.pPort->PIO_IER = d.ulPin;
}
uint32_t millis(void) { return 0; }
}

// watchdog.cpp
void watchdogEnable(uint32_t timeout) { fake::watchdog_timeout_ms = timeout; }
void watchdogReset(void) { ++fake::watchdog_resets; }

// CDC.cpp / USBCore.cpp
void Serial_::begin(uint32_t) {}
int Serial_::available(void) { return static_cast<int>(fake::usb_rx_len - fake::usb_rx_pos); }
int Serial_::read(void) { return fake::usb_rx_pos < fake::usb_rx_len ? fake::usb_rx[fake::usb_rx_pos++] : -1; }
int Serial_::availableForWrite(void) { return 511; }   // EPX_SIZE - 1, always
size_t Serial_::write(const uint8_t *buffer, size_t size) {
    if (!fake::usb_line_dtr || !fake::usb_configured) return 0;   // lineState == 0 or not configured: dropped
    if (fake::usb_free_banks <= 0) {
        ++fake::usb_blocking_writes;   // UDD_Send would spin here until the host reads
        return size;
    }
    if (!fake::usb_host_reading) --fake::usb_free_banks;   // one packet per write takes one IN bank until read
    for (size_t i = 0; i < size && fake::usb_tx_len + 1 < sizeof fake::usb_tx; ++i)
        fake::usb_tx[fake::usb_tx_len++] = static_cast<char>(buffer[i]);
    fake::usb_tx[fake::usb_tx_len] = 0;
    return size;
}
bool Serial_::dtr() { return fake::usb_line_dtr; }
Serial_::operator bool() { return fake::usb_line_dtr; }
bool USBDevice_::configured() { return fake::usb_configured; }

// Pin table: the real port and bit of every Due pin (variant.cpp); A0..A7 = pins 54..61
// carry ADC channels 7..0.
#define FAKE_ADC(n) ((n) >= 54 && (n) <= 61 ? static_cast<EAnalogChannel>(61 - (n)) : NO_ADC)
#define FAKE_PIN(n)                                                                                                    \
    {kPorts[kPinMap[n].port],                                                                                          \
     1u << kPinMap[n].bit,                                                                                             \
     static_cast<uint32_t>(ID_PIOA + kPinMap[n].port),                                                                 \
     PIO_INPUT,                                                                                                        \
     0u,                                                                                                               \
     0u,                                                                                                               \
     NO_ADC,                                                                                                           \
     FAKE_ADC(n),                                                                                                      \
     NOT_ON_PWM,                                                                                                       \
     NOT_ON_TIMER}
extern const PinDescription g_APinDescription[fake::kPins] = {
    FAKE_PIN(0),  FAKE_PIN(1),  FAKE_PIN(2),  FAKE_PIN(3),  FAKE_PIN(4),  FAKE_PIN(5),  FAKE_PIN(6),  FAKE_PIN(7),
    FAKE_PIN(8),  FAKE_PIN(9),  FAKE_PIN(10), FAKE_PIN(11), FAKE_PIN(12), FAKE_PIN(13), FAKE_PIN(14), FAKE_PIN(15),
    FAKE_PIN(16), FAKE_PIN(17), FAKE_PIN(18), FAKE_PIN(19), FAKE_PIN(20), FAKE_PIN(21), FAKE_PIN(22), FAKE_PIN(23),
    FAKE_PIN(24), FAKE_PIN(25), FAKE_PIN(26), FAKE_PIN(27), FAKE_PIN(28), FAKE_PIN(29), FAKE_PIN(30), FAKE_PIN(31),
    FAKE_PIN(32), FAKE_PIN(33), FAKE_PIN(34), FAKE_PIN(35), FAKE_PIN(36), FAKE_PIN(37), FAKE_PIN(38), FAKE_PIN(39),
    FAKE_PIN(40), FAKE_PIN(41), FAKE_PIN(42), FAKE_PIN(43), FAKE_PIN(44), FAKE_PIN(45), FAKE_PIN(46), FAKE_PIN(47),
    FAKE_PIN(48), FAKE_PIN(49), FAKE_PIN(50), FAKE_PIN(51), FAKE_PIN(52), FAKE_PIN(53), FAKE_PIN(54), FAKE_PIN(55),
    FAKE_PIN(56), FAKE_PIN(57), FAKE_PIN(58), FAKE_PIN(59), FAKE_PIN(60), FAKE_PIN(61), FAKE_PIN(62), FAKE_PIN(63),
    FAKE_PIN(64), FAKE_PIN(65), FAKE_PIN(66), FAKE_PIN(67), FAKE_PIN(68), FAKE_PIN(69), FAKE_PIN(70), FAKE_PIN(71),
    FAKE_PIN(72), FAKE_PIN(73), FAKE_PIN(74), FAKE_PIN(75), FAKE_PIN(76), FAKE_PIN(77), FAKE_PIN(78)};
