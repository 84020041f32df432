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
    {2, 13, kQdecTc0},    // base: TIOA0 PB25 / TIOB0 PB27 (D13 also drives the "L" LED buffer)
    {5, 4, kQdecTc2},     // shoulder: TIOA6 PC25 / TIOB6 PC26 (D4 is tied to PA29: keep it an input)
    {46, 47, kPinChange}, // elbow
    {48, 49, kPinChange}, // wrist pitch
    {50, 51, kPinChange}, // wrist roll
    {52, 53, kPinChange}, // gripper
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

// Hardware watchdog period (fed by the control tick, so a stuck tick or a fault handler
// resets the board; a stalled USB write in loop() does not).
static const uint32_t kHardwareWatchdogMs = 100;

} // namespace pins
} // namespace edarm
#endif
