// Test-only models of the SAM3X peripherals and the Arduino SAM core behind the stand-in
// Arduino.h (host build). Every register access of the glue lands here (StubReg), and the
// models behave like the silicon / the core as documented in arduino_fake.cpp. Tests drive
// time explicitly (pwmPeriodEnd, advanceUs) and read back pins, PWM outputs and the USB side.
#ifndef EDARM_ARDUINO_FAKE_H
#define EDARM_ARDUINO_FAKE_H

#include "Arduino.h"

namespace fake {

static const int kPins = 79;
static const int kLogSize = 8192;

// Ordered log of what the outside world sees: an output pin changing level, or a PWM
// channel's output state at the moment of that change.
struct Event {
    enum Kind { Pin, PwmOutput } kind;
    int a;                    // Pin: Arduino pin number.   PwmOutput: channel
    int b;                    // Pin: new level.            PwmOutput: 1 if the output may be high this period
    uint8_t en_may_be_high;   // bit c: PWMH output of channel c may be high in the current period
};
extern Event log[kLogSize];
extern int log_len;

void reset();             // power-on state of every model, as the core leaves it before setup()
void initVariantDone();   // nothing; kept for symmetry

// ---- pins (real Due port/bit mapping from the variant)
void setInput(int pin, bool high);   // external drive on a pin
bool outputLevel(int pin);           // level the SAM drives (PIO output)
bool isPioOutput(int pin);
bool isPeripheral(int pin, bool periph_b);   // pin muxed to its peripheral A / B
bool pullUpEnabled(int pin);
bool debounceEnabled(int pin);        // PIO input filter on, debounce (slow clock) selected
uint32_t slowClockDivider(int pin);   // PIO_SCDR.DIV of the pin's port
bool interruptEnabled(int pin);
void (*isr(int pin))(void);   // callback attached to the pin (0 if none)
bool fireEdge(int pin);       // run the core's PIOx_Handler for that pin; false if masked
// A pulse on an input that the PIO debounce filter sees: true when it would reach PIO_PDSR
// (and the pin-change interrupt) with a slow clock of slck_hz.
bool pulsePassesDebounce(int pin, double pulse_us, double slck_hz);

// A PWMH pin handed to the PWM controller (PIO_PDR with peripheral B), and the channel's
// state at that moment.
struct MuxRecord {
    int pin, channel;
    bool channel_enabled, may_be_high;
    uint32_t cmr, cprd;
};
extern MuxRecord mux[16];
extern int mux_len;

// ---- PWM controller
struct PwmChannel {
    uint32_t cmr, cprd, cdty;
    bool cdtyupd_pending;
    uint32_t cdtyupd;
    bool enabled;
};
extern PwmChannel pwm[8];
extern uint32_t pwm_os;                      // PWM_OS: bit c = PWMH c overridden
extern uint32_t pwm_oov;                     // PWM_OOV
extern int pwm_enable_writes;                // PWM_ENA writes that enabled at least one channel
extern int pwm_illegal_writes;               // CDTY/CPRD/CMR written while the channel runs (ignored by the chip)
void pwmPeriodEnd();                         // every channel reaches its period end: update registers apply
bool pwmOutputMayBeHigh(int channel);        // PWMH level somewhere in the current period (pin muxed or not)
bool pwmOutputAlwaysHigh(int channel);       // PWMH high for the whole period (brake)
bool enMayBeHigh(int en_pin, int channel);   // what the L298 EN input sees on that pin

// ---- timer counters (QDEC)
void setQdecCount(Tc *tc, int32_t count);
// A common-mode spike on both phases of a QDEC (pulse_ns long): the TC input filter drops
// it when TC_BMR.FILTER is set and it is shorter than (MAXFILT + 1) MCK cycles; otherwise
// the decoder sees both phases change at once and sets QERR.
void qdecSpike(Tc *tc, double pulse_ns);

// ---- core timing: DWT cycle counter (by address) and SysTick pending
extern uint32_t dwt_cycles_per_read;   // CYCCNT advances by this at every read (when enabled)
bool dwtCounting();
void setSysTickPending(bool pending);

// ---- watchdog, clocks, interrupts
extern uint32_t watchdog_timeout_ms;   // argument of watchdogEnable (0 = never called)
extern uint32_t watchdog_resets;
extern int interrupts_disabled;   // nesting depth of __disable_irq (0 when balanced)
bool peripheralClockEnabled(uint32_t id);

// ---- native USB (CDC)
extern bool usb_line_dtr;         // _usbLineInfo.lineState bit 0 (only SET_CONTROL_LINE_STATE changes it)
extern bool usb_configured;       // _usbConfiguration != 0
extern int usb_free_banks;        // free IN banks (2 = both)
extern bool usb_host_reading;     // host empties every bank at once; false: banks fill up
extern int usb_blocking_writes;   // write() calls that would have spun in UDD_Send
extern uint8_t usb_rx[4096];
extern size_t usb_rx_len, usb_rx_pos;
extern char usb_tx[65536];
extern size_t usb_tx_len;
void usbBusReset();   // host reset / replug: configuration lost, DTR kept
void hostSends(const char *text);
void hostDrains();   // host reads every pending IN bank

}   // namespace fake

#endif
