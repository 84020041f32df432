// Due hardware layer: moves bits between the SAM3X peripherals and the core's
// BoardInputs / BoardOutputs. No control logic here (that is Board, in the core).
#ifndef EDARM_DUE_HAL_H
#define EDARM_DUE_HAL_H

#include <stdint.h>

#include <board.h>   // the core, compiled as the Arduino library in firmware/core

namespace edarm {

class DueHal {
public:
    // Configure pins, PWM (kPwmFrequencyHz), QDECs, pin-change ISRs, ADC free-run, DWT.
    // Every bridge starts coasting (EN low) before its direction pins become outputs.
    void begin();
    void read(BoardInputs &in, bool host_connected);
    // Applies each bridge command in a safe order (see docs/firmware.md).
    void write(const BoardOutputs &out);

    static uint32_t bootId();            // 32 bits from the TRNG, new at every boot
    static ResetCause resetCause();      // from RSTC_SR.RSTTYP
    static void startCycleCounter();
    static uint32_t cycles();

private:
    void writeBridge(uint8_t j, const BridgeCommand &cmd);
    uint16_t illegal_seen_[kMaxJoints];
    bool in1_[kMaxJoints];
    bool in2_[kMaxJoints];
    uint32_t pwm_period_;
};

} // namespace edarm
#endif
