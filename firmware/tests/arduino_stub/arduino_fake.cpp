// Host-side fake of the Arduino stand-in API (test-only): records pin writes and PWM duty
// updates in one ordered log, lets a test set input levels and the USB line state, and
// captures what the sketch writes to SerialUSB. Used by test_glue_host.cpp to run the Due
// glue's setup()/loop()/sysTickHook() on the host. It models no timing and no hardware.
#include "arduino_fake.h"

#include <string.h>

SCB_Type stub_scb;
DWT_Type stub_dwt;
CoreDebug_Type stub_coredebug;
SysTick_Type stub_systick;
uint32_t SystemCoreClock = 84000000u;
Pio stub_pioa, stub_piob, stub_pioc, stub_piod;
Tc stub_tc0, stub_tc2;
Adc stub_adc;
Pwm stub_pwm;
Rstc stub_rstc;
Trng stub_trng;
Serial_ SerialUSB;

namespace fake {
Pio pin_port[kPins];   // one fake port per pin, mask bit 0: PIO_PDSR = input level
Event log[kLogSize];
int log_len = 0;
int pin_level[kPins];
int pin_mode[kPins];
void (*isr[kPins])(void);
uint16_t pwm_duty[8];
uint16_t pwm_period[8];
uint32_t pwm_polarity[8];
bool pwm_enabled[8];
uint32_t watchdog_timeout_ms = 0;
uint32_t watchdog_resets = 0;
bool dtr = false;
uint8_t usb_rx[4096];
size_t usb_rx_len = 0, usb_rx_pos = 0;
char usb_tx[65536];
size_t usb_tx_len = 0;
int interrupts_disabled = 0;

void record(Event::Kind kind, int a, int b) {
    if (log_len < kLogSize) {
        log[log_len].kind = kind;
        log[log_len].a = a;
        log[log_len].b = b;
        ++log_len;
    }
}
void setInput(int pin, bool high) { pin_port[pin].PIO_PDSR = high ? 1u : 0u; }
void reset() {
    log_len = 0;
    memset(pin_level, 0, sizeof pin_level);
    memset(pin_mode, -1, sizeof pin_mode);
    memset(isr, 0, sizeof isr);
    memset(pwm_duty, 0, sizeof pwm_duty);
    memset(pwm_period, 0, sizeof pwm_period);
    memset(pwm_polarity, 0, sizeof pwm_polarity);
    memset(pwm_enabled, 0, sizeof pwm_enabled);
    for (int p = 0; p < kPins; ++p) pin_port[p].PIO_PDSR = 0;
    watchdog_timeout_ms = 0;
    watchdog_resets = 0;
    dtr = false;
    usb_rx_len = usb_rx_pos = 0;
    usb_tx_len = 0;
    stub_trng.TRNG_ISR = TRNG_ISR_DATRDY;
    stub_trng.TRNG_ODATA = 0x5EED1234u;
    stub_rstc.RSTC_SR = 2u << RSTC_SR_RSTTYP_Pos;   // watchdog reset
}
} // namespace fake

// One fake port per pin (mask bit 0); A0..A7 = pins 54..61 carry ADC channels 7..0 as on the Due.
#define FAKE_ADC(n) ((n) >= 54 && (n) <= 61 ? static_cast<EAnalogChannel>(61 - (n)) : NO_ADC)
#define FAKE_PIN(n) {&fake::pin_port[n], 1u, 0u, PIO_INPUT, 0u, 0u, NO_ADC, FAKE_ADC(n), NOT_ON_PWM, NOT_ON_TIMER}
extern const PinDescription g_APinDescription[fake::kPins] = {
    FAKE_PIN(0),
    FAKE_PIN(1),
    FAKE_PIN(2),
    FAKE_PIN(3),
    FAKE_PIN(4),
    FAKE_PIN(5),
    FAKE_PIN(6),
    FAKE_PIN(7),
    FAKE_PIN(8),
    FAKE_PIN(9),
    FAKE_PIN(10),
    FAKE_PIN(11),
    FAKE_PIN(12),
    FAKE_PIN(13),
    FAKE_PIN(14),
    FAKE_PIN(15),
    FAKE_PIN(16),
    FAKE_PIN(17),
    FAKE_PIN(18),
    FAKE_PIN(19),
    FAKE_PIN(20),
    FAKE_PIN(21),
    FAKE_PIN(22),
    FAKE_PIN(23),
    FAKE_PIN(24),
    FAKE_PIN(25),
    FAKE_PIN(26),
    FAKE_PIN(27),
    FAKE_PIN(28),
    FAKE_PIN(29),
    FAKE_PIN(30),
    FAKE_PIN(31),
    FAKE_PIN(32),
    FAKE_PIN(33),
    FAKE_PIN(34),
    FAKE_PIN(35),
    FAKE_PIN(36),
    FAKE_PIN(37),
    FAKE_PIN(38),
    FAKE_PIN(39),
    FAKE_PIN(40),
    FAKE_PIN(41),
    FAKE_PIN(42),
    FAKE_PIN(43),
    FAKE_PIN(44),
    FAKE_PIN(45),
    FAKE_PIN(46),
    FAKE_PIN(47),
    FAKE_PIN(48),
    FAKE_PIN(49),
    FAKE_PIN(50),
    FAKE_PIN(51),
    FAKE_PIN(52),
    FAKE_PIN(53),
    FAKE_PIN(54),
    FAKE_PIN(55),
    FAKE_PIN(56),
    FAKE_PIN(57),
    FAKE_PIN(58),
    FAKE_PIN(59),
    FAKE_PIN(60),
    FAKE_PIN(61),
    FAKE_PIN(62),
    FAKE_PIN(63),
    FAKE_PIN(64),
    FAKE_PIN(65),
    FAKE_PIN(66),
    FAKE_PIN(67),
    FAKE_PIN(68),
    FAKE_PIN(69),
    FAKE_PIN(70),
    FAKE_PIN(71),
    FAKE_PIN(72),
    FAKE_PIN(73),
    FAKE_PIN(74),
    FAKE_PIN(75),
    FAKE_PIN(76),
    FAKE_PIN(77),
    FAKE_PIN(78)
};

extern "C" {
uint32_t pmc_enable_periph_clk(uint32_t) { return 0; }
uint32_t PIO_Configure(Pio *, const EPioType, const uint32_t, const uint32_t) { return 1; }
void PWMC_ConfigureChannel(Pwm *, uint32_t ch, uint32_t, uint32_t, uint32_t polarity) { fake::pwm_polarity[ch] = polarity; }
void PWMC_SetPeriod(Pwm *, uint32_t ch, uint16_t period) { fake::pwm_period[ch] = period; }
void PWMC_SetDutyCycle(Pwm *, uint32_t ch, uint16_t duty) {
    fake::pwm_duty[ch] = duty;
    fake::record(fake::Event::Duty, static_cast<int>(ch), duty);
}
void PWMC_EnableChannel(Pwm *, uint32_t ch) { fake::pwm_enabled[ch] = true; }
uint32_t adc_init(Adc *, const uint32_t, const uint32_t, const uint8_t) { return 0; }
void adc_configure_timing(Adc *, const uint8_t, const enum adc_settling_time_t, const uint8_t) {}
void adc_configure_trigger(Adc *, const enum adc_trigger_t, const uint8_t) {}
void adc_enable_channel(Adc *, const enum adc_channel_num_t) {}
void adc_start(Adc *) {}
void pinMode(uint32_t pin, uint32_t mode) {
    fake::pin_mode[pin] = static_cast<int>(mode);
    fake::isr[pin] = 0;   // like the real core: pinMode detaches the interrupt
    if (mode == INPUT_PULLUP) fake::pin_port[pin].PIO_PDSR = 1;
}
void digitalWrite(uint32_t pin, uint32_t val) {
    fake::pin_level[pin] = val ? 1 : 0;
    fake::record(fake::Event::Pin, static_cast<int>(pin), val ? 1 : 0);
}
int digitalRead(uint32_t pin) { return (fake::pin_port[pin].PIO_PDSR & 1u) ? HIGH : LOW; }
void attachInterrupt(uint32_t pin, void (*callback)(void), uint32_t) { fake::isr[pin] = callback; }
void noInterrupts(void) { ++fake::interrupts_disabled; }
void interrupts(void) { --fake::interrupts_disabled; }
uint32_t millis(void) { return 0; }
}

void watchdogEnable(uint32_t timeout) { fake::watchdog_timeout_ms = timeout; }
void watchdogReset(void) { ++fake::watchdog_resets; }

void Serial_::begin(uint32_t) {}
int Serial_::available(void) { return static_cast<int>(fake::usb_rx_len - fake::usb_rx_pos); }
int Serial_::read(void) { return fake::usb_rx_pos < fake::usb_rx_len ? fake::usb_rx[fake::usb_rx_pos++] : -1; }
int Serial_::availableForWrite(void) { return 63; }
size_t Serial_::write(const uint8_t *buffer, size_t size) {
    if (!fake::dtr) return 0;   // the real core drops bytes while no host has the port open
    for (size_t i = 0; i < size && fake::usb_tx_len + 1 < sizeof fake::usb_tx; ++i) fake::usb_tx[fake::usb_tx_len++] = static_cast<char>(buffer[i]);
    fake::usb_tx[fake::usb_tx_len] = 0;
    return size;
}
bool Serial_::dtr() { return fake::dtr; }
Serial_::operator bool() { return fake::dtr; }
