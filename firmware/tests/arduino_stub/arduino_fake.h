// Test-only fake behind the stand-in Arduino.h (see arduino_fake.cpp).
#ifndef EDARM_ARDUINO_FAKE_H
#define EDARM_ARDUINO_FAKE_H

#include "Arduino.h"

namespace fake {
static const int kPins = 79;
static const int kLogSize = 4096;
struct Event {
    enum Kind { Pin, Duty } kind;
    int a;   // pin or PWM channel
    int b;   // level or duty
};
extern Event log[kLogSize];
extern int log_len;
extern int pin_level[kPins];
extern int pin_mode[kPins];
extern void (*isr[kPins])(void);
extern uint16_t pwm_duty[8];
extern uint16_t pwm_period[8];
extern uint32_t pwm_polarity[8];
extern bool pwm_enabled[8];
extern uint32_t watchdog_timeout_ms;
extern uint32_t watchdog_resets;
extern bool dtr;
extern uint8_t usb_rx[4096];
extern size_t usb_rx_len, usb_rx_pos;
extern char usb_tx[65536];
extern size_t usb_tx_len;
extern int interrupts_disabled;
void reset();
void setInput(int pin, bool high);
} // namespace fake

#endif
