// One L298 bridge command. Shoot-through (both switches of one leg on) is not
// representable: a bridge is coasting, braking, or driven in one direction with a duty.
// The only way to build a command is through the three factories below, and the pin
// mapping (l298Pins) is total over those states, so no code path can produce IN1/IN2/EN
// levels that the L298 truth table calls shoot-through. (The L298 itself drives each leg
// complementarily from one input; see docs/firmware.md for the switch-level argument.)
#ifndef EDARM_BRIDGE_H
#define EDARM_BRIDGE_H

#include <stdint.h>

namespace edarm {

enum class BridgeMode : uint8_t { Coast = 0, Drive = 1, Brake = 2 };   // == edarm_bridge_mode

// Full duty in Q16 (the control path's drive format, gains::kQDrive).
static const int32_t kDutyFullQ16 = 65536;

class BridgeCommand {
public:
    static BridgeCommand coast() { return BridgeCommand(BridgeMode::Coast, 0); }
    static BridgeCommand brake() { return BridgeCommand(BridgeMode::Brake, 0); }
    // duty in Q16, -65536..65536 (clamped); the sign selects the diagonal that conducts. This
    // is what the control interrupt builds (no float).
    static BridgeCommand driveQ16(int32_t duty) {
        if (duty > kDutyFullQ16) duty = kDutyFullQ16;
        if (duty < -kDutyFullQ16) duty = -kDutyFullQ16;
        return BridgeCommand(BridgeMode::Drive, duty);
    }
    // duty in -1..1 (clamped; NaN coasts), rounded to Q16.
    static BridgeCommand drive(float duty) {
        if (!(duty == duty)) return coast();   // NaN never reaches a pin
        if (duty > 1.0f) duty = 1.0f;
        if (duty < -1.0f) duty = -1.0f;
        const float scaled = duty * static_cast<float>(kDutyFullQ16);
        return BridgeCommand(BridgeMode::Drive, static_cast<int32_t>(scaled >= 0.0f ? scaled + 0.5f : scaled - 0.5f));
    }
    BridgeCommand() : mode_(BridgeMode::Coast), duty_q16_(0) {}
    BridgeMode mode() const { return mode_; }
    int32_t dutyQ16() const { return duty_q16_; }   // 0 unless mode() == Drive
    float duty() const { return static_cast<float>(duty_q16_) * (1.0f / static_cast<float>(kDutyFullQ16)); }

private:
    BridgeCommand(BridgeMode m, int32_t d) : mode_(m), duty_q16_(d) {}
    BridgeMode mode_;
    int32_t duty_q16_;
};

// L298 input levels for one bridge. EN carries the PWM duty (0..1); IN1/IN2 pick the
// leg states: IN1 != IN2 drives, IN1 == IN2 with EN high brakes (both low sides on),
// EN low lets the motor run free (all four switches off).
struct L298Pins {
    bool in1;
    bool in2;
    float enable_duty;          // 0..1
    uint32_t enable_duty_q16;   // the same, 0..65536 (what the glue scales to PWM counts)
};

inline L298Pins l298Pins(const BridgeCommand &cmd) {
    L298Pins p;
    switch (cmd.mode()) {
    case BridgeMode::Drive:
        p.in1 = cmd.dutyQ16() >= 0;
        p.in2 = !p.in1;
        p.enable_duty_q16 = static_cast<uint32_t>(cmd.dutyQ16() >= 0 ? cmd.dutyQ16() : -cmd.dutyQ16());
        p.enable_duty = static_cast<float>(p.enable_duty_q16) * (1.0f / static_cast<float>(kDutyFullQ16));
        break;
    case BridgeMode::Brake:
        p.in1 = false;   // both low-side switches on
        p.in2 = false;
        p.enable_duty = 1.0f;
        p.enable_duty_q16 = kDutyFullQ16;
        break;
    case BridgeMode::Coast:
    default:
        p.in1 = false;
        p.in2 = false;
        p.enable_duty = 0.0f;
        p.enable_duty_q16 = 0;
        break;
    }
    return p;
}

}   // namespace edarm
#endif
