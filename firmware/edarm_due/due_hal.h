// Due hardware layer: moves bits between the SAM3X peripherals and the core's
// BoardInputs / BoardOutputs. No control logic here (that is Board, in the core).
// Registers are written directly (no libsam PWMC_*: they assert, which links newlib's
// stdio and heap, and PWMC_ConfigureChannel rewrites channel 0).
#ifndef EDARM_DUE_HAL_H
#define EDARM_DUE_HAL_H

#include <stdint.h>

#include <board.h>   // the core, compiled as the Arduino library in firmware/core

namespace edarm {

class DueHal {
public:
    // Earliest safe state (called from initVariant(), right after the core's init()):
    // every EN, IN1, IN2 a PIO output driven low (bridges open), D53 back from CANTX1.
    static void secureOutputs();
    // PWM configured and enabled (EN held low by the output override) before EN is muxed to
    // it; QDECs with their input filter; pin-change ISRs; debounced switch inputs; ADC
    // free-run; interrupt priorities; DWT cycle counter.
    void begin();
    void read(BoardInputs &in, bool host_connected);
    // Applies each bridge command in a safe order (see docs/firmware.md).
    void write(const BoardOutputs &out);
    // Fault handlers: every EN forced low at once (PWM output override), IN1 = IN2 = 0.
    // Touches only registers and constant tables, so it works with a corrupted stack or RAM.
    static void emergencyStop();

    static uint32_t bootId();          // 32 bits from the TRNG, new at every boot
    static ResetCause resetCause();    // from RSTC_SR.RSTTYP
    static void startCycleCounter();   // DWT by address (CMSIS V2.11 has no DWT definitions)
    static uint32_t cycles();

private:
    void writeBridge(uint8_t j, const BridgeCommand &cmd);
    uint16_t illegal_seen_[kMaxJoints];
    bool in1_[kMaxJoints];
    bool in2_[kMaxJoints];
    uint32_t pwm_period_;
};

}   // namespace edarm
#endif
