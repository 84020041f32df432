// Due glue: the only code besides the sketch that includes Arduino.h.
#include <Arduino.h>

#include "due_hal.h"
#include "edarm_pins.h"

#include <quadrature.h>

namespace edarm {

namespace {

QuadratureDecoder g_decoder[pins::kJoints];   // pin-change encoders (updated in ISRs)

inline bool fastRead(uint8_t pin) {
    const PinDescription &d = g_APinDescription[pin];
    return (d.pPort->PIO_PDSR & d.ulPin) != 0;
}

// Direction pins change rarely (only when a bridge changes mode or direction), so the
// plain digitalWrite() is fast enough and keeps the write order observable in tests.
inline void setPin(uint8_t pin, bool high) { digitalWrite(pin, high ? HIGH : LOW); }

// One ISR per joint (attachInterrupt takes a plain function): both edges of A and B.
template <uint8_t J>
void encoderIsr() {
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
    // like the software decoder); MAXFILT rejects glitches shorter than ~6 MCK cycles.
    tc->TC_CHANNEL[0].TC_CMR = TC_CMR_TCCLKS_XC0;
    tc->TC_BMR = TC_BMR_QDEN | TC_BMR_POSEN | TC_BMR_EDGPHA | TC_BMR_MAXFILT(1);
    tc->TC_CHANNEL[0].TC_CCR = TC_CCR_CLKEN | TC_CCR_SWTRG;
}

Tc *qdecBlock(pins::EncoderKind kind) { return kind == pins::kQdecTc0 ? TC0 : TC2; }

} // namespace

void DueHal::begin() {
    // Bridges first: EN low (coast) before anything else can drive a motor.
    pmc_enable_periph_clk(ID_PWM);
    pwm_period_ = static_cast<uint32_t>(SystemCoreClock / gains::kPwmFrequencyHz);   // 4200 at 84 MHz / 20 kHz
    for (uint8_t j = 0; j < pins::kJoints; ++j) {
        const pins::BridgePins &p = pins::kBridge[j];
        const PinDescription &en = g_APinDescription[p.enable];
        PIO_Configure(en.pPort, PIO_PERIPH_B, en.ulPin, PIO_DEFAULT);
        // CPOL = 1: the PWMH output is high for the duty part of the period.
        PWMC_ConfigureChannel(PWM, p.pwm_channel, PWM_CMR_CPRE_MCK, 0, PWM_CMR_CPOL);
        PWMC_SetPeriod(PWM, p.pwm_channel, static_cast<uint16_t>(pwm_period_));
        PWMC_SetDutyCycle(PWM, p.pwm_channel, 0);
        PWMC_EnableChannel(PWM, p.pwm_channel);
        pinMode(p.in1, OUTPUT);
        pinMode(p.in2, OUTPUT);
        setPin(p.in1, false);
        setPin(p.in2, false);
        in1_[j] = false;
        in2_[j] = false;
    }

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

    for (uint8_t j = 0; j < pins::kJoints; ++j) pinMode(pins::kLimitSwitch[j], INPUT_PULLUP);
    pinMode(pins::kEstop, INPUT_PULLUP);

    // Shunts: ADC in free-running mode over the six channels; the tick reads the latest
    // conversion (ADC_CDR) instead of a blocking analogRead().
    pmc_enable_periph_clk(ID_ADC);
    adc_init(ADC, SystemCoreClock, ADC_FREQ_MAX, ADC_STARTUP_FAST);
    adc_configure_timing(ADC, 0, ADC_SETTLING_TIME_3, 1);
    adc_configure_trigger(ADC, ADC_TRIG_SW, 1);
    for (uint8_t j = 0; j < pins::kJoints; ++j)
        adc_enable_channel(ADC, static_cast<adc_channel_num_t>(g_APinDescription[pins::kShuntPin[j]].ulADCChannelNumber));
    adc_start(ADC);

    startCycleCounter();
}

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
        in.current_a[j] = static_cast<float>(raw) * (pins::kAdcReferenceV / pins::kAdcFullScale) / gains::kShuntOhms;
        const bool level = fastRead(pins::kLimitSwitch[j]);
        in.limit_switch[j] = pins::kLimitClosedIsLow ? !level : level;
    }
    in.estop_input = fastRead(pins::kEstop);   // NC contact: high = pressed or broken
    in.host_connected = host_connected;
}

void DueHal::writeBridge(uint8_t j, const BridgeCommand &cmd) {
    const pins::BridgePins &p = pins::kBridge[j];
    const L298Pins levels = l298Pins(cmd);
    uint32_t duty = static_cast<uint32_t>(levels.enable_duty * static_cast<float>(pwm_period_) + 0.5f);
    if (duty > pwm_period_) duty = pwm_period_;
    if (levels.in1 != in1_[j] || levels.in2 != in2_[j]) {
        // Direction pins change only while EN is low (coast), so every intermediate
        // state is a coast, never a half-switched bridge.
        PWMC_SetDutyCycle(PWM, p.pwm_channel, 0);
        setPin(p.in1, levels.in1);
        setPin(p.in2, levels.in2);
        in1_[j] = levels.in1;
        in2_[j] = levels.in2;
    }
    PWMC_SetDutyCycle(PWM, p.pwm_channel, static_cast<uint16_t>(duty));
}

void DueHal::write(const BoardOutputs &out) {
    for (uint8_t j = 0; j < pins::kJoints; ++j) writeBridge(j, out.bridge[j]);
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
    CoreDebug->DEMCR |= CoreDebug_DEMCR_TRCENA_Msk;
    DWT->CYCCNT = 0;
    DWT->CTRL |= DWT_CTRL_CYCCNTENA_Msk;
}

uint32_t DueHal::cycles() { return DWT->CYCCNT; }

} // namespace edarm
