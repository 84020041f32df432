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

enum class BridgeMode : uint8_t { Coast = 0, Drive = 1, Brake = 2 };  // == edarm_bridge_mode

class BridgeCommand {
public:
    static BridgeCommand coast() { return BridgeCommand(BridgeMode::Coast, 0.0f); }
    static BridgeCommand brake() { return BridgeCommand(BridgeMode::Brake, 0.0f); }
    // duty in -1..1 (clamped; NaN coasts); the sign selects the diagonal that conducts.
    static BridgeCommand drive(float duty) {
        if (!(duty == duty)) return coast();  // NaN never reaches a pin
        if (duty > 1.0f) duty = 1.0f;
        if (duty < -1.0f) duty = -1.0f;
        return BridgeCommand(BridgeMode::Drive, duty);
    }
    BridgeCommand() : mode_(BridgeMode::Coast), duty_(0.0f) {}
    BridgeMode mode() const { return mode_; }
    float duty() const { return duty_; }   // 0 unless mode() == Drive
private:
    BridgeCommand(BridgeMode m, float d) : mode_(m), duty_(d) {}
    BridgeMode mode_;
    float duty_;
};

// L298 input levels for one bridge. EN carries the PWM duty (0..1); IN1/IN2 pick the
// leg states: IN1 != IN2 drives, IN1 == IN2 with EN high brakes (both low sides on),
// EN low lets the motor run free (all four switches off).
struct L298Pins {
    bool in1;
    bool in2;
    float enable_duty;  // 0..1
};

inline L298Pins l298Pins(const BridgeCommand &cmd) {
    L298Pins p;
    switch (cmd.mode()) {
    case BridgeMode::Drive:
        p.in1 = cmd.duty() >= 0.0f;
        p.in2 = !p.in1;
        p.enable_duty = cmd.duty() >= 0.0f ? cmd.duty() : -cmd.duty();
        break;
    case BridgeMode::Brake:
        p.in1 = false;  // both low-side switches on
        p.in2 = false;
        p.enable_duty = 1.0f;
        break;
    case BridgeMode::Coast:
    default:
        p.in1 = false;
        p.in2 = false;
        p.enable_duty = 0.0f;
        break;
    }
    return p;
}

} // namespace edarm
#endif
