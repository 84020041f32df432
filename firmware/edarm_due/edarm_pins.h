// The one pin map of the Arduino Due retrofit (docs/firmware.md has the wiring table).
// Bridge / encoder / switch index j = joint j of config/ed7220c.toml (base .. gripper).
// Hardware facts (pins, peripheral channels) live here; behaviour lives in the core.
#ifndef EDARM_PINS_H
#define EDARM_PINS_H

#include <stdint.h>

namespace edarm {
namespace pins {

static const uint8_t kJoints = 6;

// L298 inputs per bridge: IN1/IN2 plain outputs, EN on a PWM controller output
// (PWMHx, peripheral B) at kPwmFrequencyHz from the generated header.
struct BridgePins {
    uint8_t in1;
    uint8_t in2;
    uint8_t enable;        // Arduino pin number of the PWMH output
    uint8_t pwm_channel;   // SAM3X PWM controller channel driving that pin
};
static const BridgePins kBridge[kJoints] = {
    {22, 23, 35, 0},   // base        EN = D35 PC3  PWMH0
    {24, 25, 37, 1},   // shoulder    EN = D37 PC5  PWMH1
    {26, 27, 39, 2},   // elbow       EN = D39 PC7  PWMH2
    {28, 29, 41, 3},   // wrist pitch EN = D41 PC9  PWMH3
    {30, 31, 44, 5},   // wrist roll  EN = D44 PC19 PWMH5
    {32, 33, 45, 6},   // gripper     EN = D45 PC18 PWMH6
};

// Encoders: the two hardware quadrature decoders where the pins allow (TC0: D2/D13,
// TC2: D5/D4), pin-change interrupts on both channels for the rest.
enum EncoderKind : uint8_t { kQdecTc0 = 0, kQdecTc2 = 1, kPinChange = 2 };
struct EncoderPins {
    uint8_t a;
    uint8_t b;
    EncoderKind kind;
};
static const EncoderPins kEncoder[kJoints] = {
    {2, 13, kQdecTc0},      // base: TIOA0 PB25 / TIOB0 PB27 (D13 also drives the "L" LED buffer)
    {5, 4, kQdecTc2},       // shoulder: TIOA6 PC25 / TIOB6 PC26 (D4 is tied to PA29: keep it an input)
    {46, 47, kPinChange},   // elbow
    {48, 49, kPinChange},   // wrist pitch
    {50, 51, kPinChange},   // wrist roll
    {52, 53, kPinChange},   // gripper
};

// Limit switches: contact to GND, internal pull-up (3.3 V, no level shifting needed).
static const uint8_t kLimitSwitch[kJoints] = {34, 36, 38, 40, 42, 43};
static const bool kLimitClosedIsLow = true;

// E-stop: normally-closed contact to GND with pull-up. HIGH = pressed OR wire broken
// (fail-safe). Without a button, a jumper D3-GND is required to run.
static const uint8_t kEstop = 3;

// Shunt voltages (L298 SENSE pins through an RC filter) on A0..A5 = Arduino pins 54..59.
static const uint8_t kShuntPin[kJoints] = {54, 55, 56, 57, 58, 59};
static const float kAdcReferenceV = 3.3f;     // Due ADC reference (ADVREF tied to 3.3 V)
static const float kAdcFullScale = 4095.0f;   // 12-bit conversion

// Hardware watchdog (fed at the end of every completed control tick, so a hung tick or a
// fault handler resets the board; a stalled USB write in loop() does not). The core's
// watchdogEnable(ms) computes WDV = ms * 256 / 1000 assuming a 32.768 kHz slow clock, but it
// never starts the crystal: the watchdog runs from the SAM3X slow RC oscillator, 20..44 kHz
// (datasheet electrical characteristics), so the real timeout is WDV * 128 / f_RC.
// Requested 50 ms -> WDV 12 -> 34.9 ms (44 kHz) .. 76.8 ms (20 kHz). The shortest must stay
// well above the longest legitimate gap between feeds (the boot path from watchdogSetup()
// to the end of setup(), a few ms; then one tick, 1 ms); the longest bounds how long a hung
// tick can leave the last duty on the bridges.
static const uint32_t kHardwareWatchdogMs = 50;
static const uint32_t kSlowRcMinHz = 20000;
static const uint32_t kSlowRcMaxHz = 44000;
static const uint32_t kWatchdogWdv = kHardwareWatchdogMs * 256u / 1000u;   // what the core programs
static const uint32_t kWatchdogMinUs = kWatchdogWdv * 128u * 1000u / (kSlowRcMaxHz / 1000u);
static const uint32_t kWatchdogMaxUs = kWatchdogWdv * 128u * 1000u / (kSlowRcMinHz / 1000u);

// Interrupt priorities (0 = highest of 16). Encoder pin-change ISRs first (a delayed edge
// is a lost count); then the control tick (SysTick: a USB interrupt that spins inside an
// EP0 transfer must not starve it); USB last: its hardware NAKs until served.
static const uint8_t kPriorityEncoders = 0;
static const uint8_t kPriorityControlTick = 4;
static const uint8_t kPriorityUsb = 8;

// Quadrature decoder input filter (TC_BMR.FILTER + MAXFILT): pulses shorter than
// (MAXFILT + 1) MCK cycles on PHA/PHB are dropped. 63 -> 64 / 84 MHz = 0.76 us: far below
// the shortest legitimate phase interval (tens of us even with a motor at full speed), above
// the sub-microsecond spikes the L298's switching couples into long encoder leads.
static const uint32_t kQdecMaxFilt = 63;

// PIO debounce filter on the limit switches and the e-stop (slow clock / 2(DIV+1)): pulses
// shorter than (DIV+1) slow-clock periods are rejected, pulses of 2(DIV+1) periods pass.
// DIV 21 -> rejected below 0.50 ms (RC at 44 kHz) .. 1.10 ms (20 kHz); passed above
// 1.0 .. 2.2 ms. Board::tick() then requires board.input_debounce_samples equal samples.
static const uint32_t kSwitchDebounceDiv = 21;

}   // namespace pins
}   // namespace edarm
#endif
