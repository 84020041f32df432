// Due glue: the only code besides the sketch that includes Arduino.h.
#include <Arduino.h>

#include "due_hal.h"
#include "edarm_pins.h"

#include <quadrature.h>

// The core's CMSIS (core_cm3.h V2.11) has no DWT definitions: reach the cycle counter by
// address (ARMv7-M architecture: DWT_CTRL 0xE0001000, DWT_CYCCNT 0xE0001004).
#ifndef EDARM_CORE_REGISTER
#define EDARM_CORE_REGISTER(address) (*reinterpret_cast<volatile uint32_t *>(address))
#endif

namespace edarm {

namespace {

const uint32_t kDwtCtrl = 0xE0001000u;
const uint32_t kDwtCyccnt = 0xE0001004u;
const uint32_t kDwtCtrlCyccntEna = 1u << 0;

QuadratureDecoder g_decoder[pins::kJoints];   // pin-change encoders (updated in ISRs)

inline bool fastRead(uint8_t pin) {
    const PinDescription &d = g_APinDescription[pin];
    return (d.pPort->PIO_PDSR & d.ulPin) != 0;
}

// Bridge pins are PIO outputs (secureOutputs() makes them so before any write): set / clear
// straight through PIO_SODR / PIO_CODR, what digitalWrite() ends in for an output, without its
// table lookup, PIO_OSR test and libsam call (~25 instructions a pin). A holding joint whose
// drive changes sign changes direction in the control interrupt, up to every tick.
inline void setPin(uint8_t pin, bool high) {
    const PinDescription &d = g_APinDescription[pin];
    if (high) d.pPort->PIO_SODR = d.ulPin;
    else d.pPort->PIO_CODR = d.ulPin;
}

uint32_t enableMask() {
    uint32_t m = 0;
    for (uint8_t j = 0; j < pins::kJoints; ++j) m |= 1u << pins::kBridge[j].pwm_channel;
    return m;   // PWM_OSS/OSC/ENA: bit c = PWMH output / channel c
}

// One ISR per joint (attachInterrupt takes a plain function): both edges of A and B.
template <uint8_t J> void encoderIsr() {
    g_decoder[J].update(fastRead(pins::kEncoder[J].a), fastRead(pins::kEncoder[J].b));
}
typedef void (*Isr)();
const Isr kEncoderIsr[pins::kJoints] = {encoderIsr<0>, encoderIsr<1>, encoderIsr<2>,
                                        encoderIsr<3>, encoderIsr<4>, encoderIsr<5>};

void setupQdec(Tc *tc, uint32_t peripheral_id, uint8_t pin_a, uint8_t pin_b) {
    pmc_enable_periph_clk(peripheral_id);
    const PinDescription &a = g_APinDescription[pin_a];
    const PinDescription &b = g_APinDescription[pin_b];
    PIO_Configure(a.pPort, PIO_PERIPH_B, a.ulPin, PIO_DEFAULT);
    PIO_Configure(b.pPort, PIO_PERIPH_B, b.ulPin, PIO_DEFAULT);
    // Channel 0 counts position from XC0 (the decoder), both edges of both phases (x4,
    // like the software decoder). FILTER enables the input filter; without it MAXFILT does
    // nothing. MAXFILT = 63: phase pulses shorter than 64 MCK cycles (0.76 us) are dropped.
    tc->TC_CHANNEL[0].TC_CMR = TC_CMR_TCCLKS_XC0;
    tc->TC_BMR = TC_BMR_QDEN | TC_BMR_POSEN | TC_BMR_EDGPHA | TC_BMR_FILTER | TC_BMR_MAXFILT(pins::kQdecMaxFilt);
    tc->TC_CHANNEL[0].TC_CCR = TC_CCR_CLKEN | TC_CCR_SWTRG;
}

Tc *qdecBlock(pins::EncoderKind kind) { return kind == pins::kQdecTc0 ? TC0 : TC2; }

// Limit switch / e-stop: pull-up input (pinMode turns the PIO filter off), then the PIO
// debounce filter on that pin. PIO_SCDR is one divider per port, shared by its filtered pins.
void debouncedSwitchInput(uint8_t pin) {
    pinMode(pin, INPUT_PULLUP);
    const PinDescription &d = g_APinDescription[pin];
    d.pPort->PIO_SCDR = PIO_SCDR_DIV(pins::kSwitchDebounceDiv);
    d.pPort->PIO_DIFSR = d.ulPin;   // debounce (divided slow clock), not the MCK glitch filter
    d.pPort->PIO_IFER = d.ulPin;
}

}   // namespace

void DueHal::secureOutputs() {
    for (uint8_t j = 0; j < pins::kJoints; ++j) {
        const pins::BridgePins &p = pins::kBridge[j];
        pinMode(p.enable, OUTPUT);   // PIO output, low: the bridge is open until PWM takes over
        pinMode(p.in1, OUTPUT);
        pinMode(p.in2, OUTPUT);
        setPin(p.enable, false);
        setPin(p.in1, false);
        setPin(p.in2, false);
    }
    // The core's init() muxes D53 (PB14) to CANTX1, which drives the pin; the gripper's
    // encoder B buffer drives it too. Make it an input before anything else runs.
    pinMode(pins::kEncoder[5].b, INPUT);
}

void DueHal::begin() {
    secureOutputs();
    for (uint8_t j = 0; j < pins::kJoints; ++j) {
        in1_[j] = false;
        in2_[j] = false;
    }

    // PWM, written register by register (libsam's PWMC_ConfigureChannel would set
    // PWM_CMR0 = 1, i.e. MCK/2 and CPOL = 0, on the base bridge). Every channel is
    // configured while disabled: clock MCK, left aligned, CPOL = 1 (PWMH high for CDTY
    // counts), period MCK / pwm_frequency_hz, duty 0. The override holds every EN low,
    // then one PWM_ENA write starts all channels together.
    pmc_enable_periph_clk(ID_PWM);
    pwm_period_ = static_cast<uint32_t>(SystemCoreClock / gains::kPwmFrequencyHz);   // 4200 at 84 MHz / 20 kHz
    const uint32_t en_mask = enableMask();
    PWM->PWM_DIS = en_mask;
    for (uint8_t j = 0; j < pins::kJoints; ++j) {
        PwmCh_num &ch = PWM->PWM_CH_NUM[pins::kBridge[j].pwm_channel];
        ch.PWM_CMR = PWM_CMR_CPRE_MCK | PWM_CMR_CPOL;
        ch.PWM_CPRD = pwm_period_;
        ch.PWM_CDTY = 0;
    }
    PWM->PWM_OOV = PWM->PWM_OOV & ~en_mask;   // override value of PWMHc: low
    PWM->PWM_OSS = en_mask;                   // override now
    PWM->PWM_ENA = en_mask;
    // Only now hand EN to the PWM controller (it outputs the overridden low), then release
    // the override: the running waveform is duty 0, still low.
    for (uint8_t j = 0; j < pins::kJoints; ++j) {
        const PinDescription &en = g_APinDescription[pins::kBridge[j].enable];
        PIO_Configure(en.pPort, PIO_PERIPH_B, en.ulPin, PIO_DEFAULT);
    }
    PWM->PWM_OSC = en_mask;

    // Encoders.
    for (uint8_t j = 0; j < pins::kJoints; ++j) {
        const pins::EncoderPins &e = pins::kEncoder[j];
        illegal_seen_[j] = 0;
        if (e.kind == pins::kQdecTc0) {
            setupQdec(TC0, ID_TC0, e.a, e.b);
        } else if (e.kind == pins::kQdecTc2) {
            setupQdec(TC2, ID_TC6, e.a, e.b);   // TC2 channel 0 is peripheral TC6
        } else {
            // pinMode() detaches a pin's interrupt, so configure before attaching.
            pinMode(e.a, INPUT);
            pinMode(e.b, INPUT);
            g_decoder[j].reset(fastRead(e.a), fastRead(e.b));
            attachInterrupt(digitalPinToInterrupt(e.a), kEncoderIsr[j], CHANGE);
            attachInterrupt(digitalPinToInterrupt(e.b), kEncoderIsr[j], CHANGE);
        }
    }

    for (uint8_t j = 0; j < pins::kJoints; ++j) debouncedSwitchInput(pins::kLimitSwitch[j]);
    debouncedSwitchInput(pins::kEstop);

    // Shunts: ADC in free-running mode over the six channels; the tick reads the latest
    // conversion (ADC_CDR) instead of a blocking analogRead().
    pmc_enable_periph_clk(ID_ADC);
    adc_init(ADC, SystemCoreClock, ADC_FREQ_MAX, ADC_STARTUP_FAST);
    adc_configure_timing(ADC, 0, ADC_SETTLING_TIME_3, 1);
    adc_configure_trigger(ADC, ADC_TRIG_SW, 1);
    for (uint8_t j = 0; j < pins::kJoints; ++j)
        adc_enable_channel(ADC,
                           static_cast<adc_channel_num_t>(g_APinDescription[pins::kShuntPin[j]].ulADCChannelNumber));
    adc_start(ADC);

    // Priorities after attachInterrupt(): its first call sets PIOA..D to 0 itself; the core
    // left SysTick at 15 and USB (UDD_Init) at 0, level with the encoders.
    NVIC_SetPriority(PIOA_IRQn, pins::kPriorityEncoders);
    NVIC_SetPriority(PIOB_IRQn, pins::kPriorityEncoders);
    NVIC_SetPriority(PIOC_IRQn, pins::kPriorityEncoders);
    NVIC_SetPriority(PIOD_IRQn, pins::kPriorityEncoders);
    NVIC_SetPriority(SysTick_IRQn, pins::kPriorityControlTick);
    NVIC_SetPriority(UOTGHS_IRQn, pins::kPriorityUsb);

    startCycleCounter();
}

namespace {
// The shunt scale for the control interrupt's integer current: mA = count * this / 1000
// (computed once at start-up; the tick only multiplies and divides integers).
const uint32_t kAdcMicroampsPerCount =
    static_cast<uint32_t>(pins::kAdcReferenceV / pins::kAdcFullScale / gains::kShuntOhms * 1.0e6f + 0.5f);
}   // namespace

void DueHal::read(BoardInputs &in, bool host_connected) {
    for (uint8_t j = 0; j < pins::kJoints; ++j) {
        const pins::EncoderPins &e = pins::kEncoder[j];
        if (e.kind == pins::kPinChange) {
            in.encoder_count[j] = g_decoder[j].count();   // 32-bit aligned read: atomic on M3
            const uint16_t total = g_decoder[j].illegalTotal();
            in.encoder_illegal[j] = static_cast<uint16_t>(total - illegal_seen_[j]);
            illegal_seen_[j] = total;
        } else {
            Tc *tc = qdecBlock(e.kind);
            in.encoder_count[j] = static_cast<int32_t>(tc->TC_CHANNEL[0].TC_CV);
            // QERR: phase A and B changed together since the last read (read clears it).
            in.encoder_illegal[j] = (tc->TC_QISR & TC_QISR_QERR) ? 1 : 0;
        }
        const uint32_t raw = ADC->ADC_CDR[g_APinDescription[pins::kShuntPin[j]].ulADCChannelNumber] & 0xFFFu;
        in.current_ma[j] =
            static_cast<int32_t>((raw * kAdcMicroampsPerCount + 500u) / 1000u);   // integer: no float in the tick
        const bool level = fastRead(pins::kLimitSwitch[j]);
        in.limit_switch[j] = pins::kLimitClosedIsLow ? !level : level;
    }
    in.estop_input = fastRead(pins::kEstop);   // NC contact: high = pressed or broken
    in.host_connected = host_connected;
}

void DueHal::writeBridge(uint8_t j, const BridgeCommand &cmd) {
    const pins::BridgePins &p = pins::kBridge[j];
    const L298Pins levels = l298Pins(cmd);
    uint32_t duty = (levels.enable_duty_q16 * pwm_period_ + (kDutyFullQ16 >> 1)) >> 16;   // Q16 -> PWM counts
    if (duty > pwm_period_) duty = pwm_period_;
    PwmCh_num &ch = PWM->PWM_CH_NUM[p.pwm_channel];
    const uint32_t en_bit = 1u << p.pwm_channel;
    if (levels.in1 != in1_[j] || levels.in2 != in2_[j]) {
        // A running channel takes a new duty only at its next period start (CDTYUPD), so
        // "duty 0, then IN1/IN2" would switch the legs under the old duty. The output
        // override forces EN low at once; the new duty and the release of the override
        // (OSCUPD) both take effect at the next period start. Every intermediate state
        // is a coast.
        PWM->PWM_OSS = en_bit;
        setPin(p.in1, levels.in1);
        setPin(p.in2, levels.in2);
        in1_[j] = levels.in1;
        in2_[j] = levels.in2;
        ch.PWM_CDTYUPD = duty;
        PWM->PWM_OSCUPD = en_bit;
        return;
    }
    ch.PWM_CDTYUPD = duty;
}

void DueHal::write(const BoardOutputs &out) {
    for (uint8_t j = 0; j < pins::kJoints; ++j) writeBridge(j, out.bridge[j]);
}

void DueHal::emergencyStop() {
    const uint32_t en_mask = enableMask();
    PWM->PWM_OOV = PWM->PWM_OOV & ~en_mask;
    PWM->PWM_OSS = en_mask;   // EN low now, whatever the duty registers hold
    for (uint8_t j = 0; j < pins::kJoints; ++j) {
        const pins::BridgePins &p = pins::kBridge[j];
        const uint8_t low[3] = {p.in1, p.in2, p.enable};   // EN too, in case it is still a PIO output
        for (uint8_t k = 0; k < 3; ++k) {
            const PinDescription &d = g_APinDescription[low[k]];
            d.pPort->PIO_CODR = d.ulPin;
        }
    }
}

uint32_t DueHal::bootId() {
    pmc_enable_periph_clk(ID_TRNG);
    TRNG->TRNG_CR = TRNG_CR_KEY(0x524E47u) | TRNG_CR_ENABLE;
    for (uint32_t spin = 0; spin < 100000u; ++spin) {   // ready within ~84 clock cycles
        if (TRNG->TRNG_ISR & TRNG_ISR_DATRDY) return TRNG->TRNG_ODATA;
    }
    return SysTick->VAL ^ 0xA5A5A5A5u;   // TRNG did not answer: still differs between boots most of the time
}

ResetCause DueHal::resetCause() {
    const uint32_t type = (RSTC->RSTC_SR & RSTC_SR_RSTTYP_Msk) >> RSTC_SR_RSTTYP_Pos;
    switch (type) {
    case 2: return ResetCause::Watchdog;
    case 3: return ResetCause::Software;   // includes the 1200-baud touch before flashing
    case 4: return ResetCause::User;       // NRST (reset button)
    default: return ResetCause::PowerOn;   // 0 general (power-up), 1 backup
    }
}

void DueHal::startCycleCounter() {
    CoreDebug->DEMCR = CoreDebug->DEMCR | CoreDebug_DEMCR_TRCENA_Msk;   // DWT needs trace enabled
    EDARM_CORE_REGISTER(kDwtCyccnt) = 0;
    EDARM_CORE_REGISTER(kDwtCtrl) = EDARM_CORE_REGISTER(kDwtCtrl) | kDwtCtrlCyccntEna;
}

uint32_t DueHal::cycles() { return EDARM_CORE_REGISTER(kDwtCyccnt); }

}   // namespace edarm
