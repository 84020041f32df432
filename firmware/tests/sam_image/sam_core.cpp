// Stand-in for the parts of the Arduino SAM core (startup, main, init, libsam, wiring,
// WInterrupts, watchdog, a CDC shell) that the glue links against, for the full-image
// link of `make -C firmware image`: glue + portable core + this file + newlib-nano. Written
// from the core's documented behaviour; register-level and minimal, it is what lets the
// size and the forbidden-symbol check see a whole firmware image. TEST-ONLY: the firmware
// users flash is built with the real core (arduino-cli / PlatformIO, docs/firmware.md).
// The real core adds its USB stack, Print/Stream and the UART drivers (roughly 10-15 KB of
// flash), which this image does not contain.
#include <Arduino.h>

#include <stddef.h>

static_assert(offsetof(Pwm, PWM_OOV) == 0x44, "PWM_OOV offset");
static_assert(offsetof(Pwm, PWM_OSCUPD) == 0x58, "PWM_OSCUPD offset");
static_assert(offsetof(Pwm, PWM_CH_NUM) == 0x200, "PWM_CH_NUM offset");
static_assert(sizeof(PwmCh_num) == 0x20, "PWM channel block");
static_assert(offsetof(Pio, PIO_SCDR) == 0x8C, "PIO_SCDR offset");
static_assert(offsetof(Pio, PIO_OWER) == 0xA0, "PIO_OWER offset");
static_assert(offsetof(Tc, TC_BMR) == 0xC4, "TC_BMR offset");
static_assert(offsetof(Tc, TC_QISR) == 0xD4, "TC_QISR offset");
static_assert(offsetof(Adc, ADC_CDR) == 0x50, "ADC_CDR offset");
static_assert(offsetof(Trng, TRNG_ODATA) == 0x50, "TRNG_ODATA offset");
static_assert(offsetof(Uotghs, UOTGHS_DEVEPTISR) == 0x130, "UOTGHS_DEVEPTISR offset");
static_assert(offsetof(NVIC_Type, IP) == 0x300, "NVIC IP offset");
static_assert(offsetof(SCB_Type, SHP) == 0x18, "SCB SHP offset");

extern "C" int sysTickHook(void);
void setup(void);
void loop(void);

namespace {
struct PinMap {
    uint8_t port, bit;
};
constexpr PinMap kPinMap[79] = {
    {0, 8},  {0, 9},  {1, 25}, {2, 28}, {2, 26}, {2, 25}, {2, 24}, {2, 23}, {2, 22}, {2, 21}, {2, 29}, {3, 7},
    {3, 8},  {1, 27}, {3, 4},  {3, 5},  {0, 13}, {0, 12}, {0, 11}, {0, 10}, {1, 12}, {1, 13}, {1, 26}, {0, 14},
    {0, 15}, {3, 0},  {3, 1},  {3, 2},  {3, 3},  {3, 6},  {3, 9},  {0, 7},  {3, 10}, {2, 1},  {2, 2},  {2, 3},
    {2, 4},  {2, 5},  {2, 6},  {2, 7},  {2, 8},  {2, 9},  {0, 19}, {0, 20}, {2, 19}, {2, 18}, {2, 17}, {2, 16},
    {2, 15}, {2, 14}, {2, 13}, {2, 12}, {1, 21}, {1, 14}, {0, 16}, {0, 24}, {0, 23}, {0, 22}, {0, 6},  {0, 4},
    {0, 3},  {0, 2},  {1, 17}, {1, 18}, {1, 19}, {1, 20}, {1, 15}, {1, 16}, {0, 1},  {0, 0},  {0, 17}, {0, 18},
    {2, 30}, {0, 21}, {0, 25}, {0, 26}, {0, 27}, {0, 28}, {1, 23},
};
volatile uint32_t g_ms;
void (*g_callbacks[4][32])(void);
volatile uint8_t g_cdc_line_state;   // set by SET_CONTROL_LINE_STATE in the real core
volatile uint32_t g_usb_configuration;
uint8_t g_cdc_rx[512];
volatile uint32_t g_cdc_rx_head, g_cdc_rx_tail;
volatile uint8_t *const kUsbFifo = reinterpret_cast<volatile uint8_t *>(0x20180000u + 3u * 0x8000u);
Pio *port(uint8_t p) { return p == 0 ? PIOA : p == 1 ? PIOB : p == 2 ? PIOC : PIOD; }

volatile uint32_t &reg(uint32_t address) { return *reinterpret_cast<volatile uint32_t *>(address); }
const uint32_t kPmcPcer0 = 0x400E0610u, kPmcPcer1 = 0x400E0700u;
const uint32_t kWdtCr = 0x400E1A50u, kWdtMr = 0x400E1A54u;

void dispatch(uint8_t p) {
    uint32_t isr = port(p)->PIO_ISR;
    for (uint8_t i = 0; i < 32; ++i, isr >>= 1)
        if ((isr & 1u) && g_callbacks[p][i]) g_callbacks[p][i]();
}
}   // namespace

// The variant's pin table (port, bit, ADC channel of A0..A7), literal addresses so it
// stays in flash like the real one.
extern "C" const PinDescription g_APinDescription[79] = {
    {(Pio *)0x400E0E00U, 1u << 8, 11u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},    // D0
    {(Pio *)0x400E0E00U, 1u << 9, 11u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},    // D1
    {(Pio *)0x400E1000U, 1u << 25, 12u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D2
    {(Pio *)0x400E1200U, 1u << 28, 13u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D3
    {(Pio *)0x400E1200U, 1u << 26, 13u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D4
    {(Pio *)0x400E1200U, 1u << 25, 13u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D5
    {(Pio *)0x400E1200U, 1u << 24, 13u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D6
    {(Pio *)0x400E1200U, 1u << 23, 13u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D7
    {(Pio *)0x400E1200U, 1u << 22, 13u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D8
    {(Pio *)0x400E1200U, 1u << 21, 13u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D9
    {(Pio *)0x400E1200U, 1u << 29, 13u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D10
    {(Pio *)0x400E1400U, 1u << 7, 14u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},    // D11
    {(Pio *)0x400E1400U, 1u << 8, 14u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},    // D12
    {(Pio *)0x400E1000U, 1u << 27, 12u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D13
    {(Pio *)0x400E1400U, 1u << 4, 14u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},    // D14
    {(Pio *)0x400E1400U, 1u << 5, 14u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},    // D15
    {(Pio *)0x400E0E00U, 1u << 13, 11u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D16
    {(Pio *)0x400E0E00U, 1u << 12, 11u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D17
    {(Pio *)0x400E0E00U, 1u << 11, 11u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D18
    {(Pio *)0x400E0E00U, 1u << 10, 11u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D19
    {(Pio *)0x400E1000U, 1u << 12, 12u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D20
    {(Pio *)0x400E1000U, 1u << 13, 12u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D21
    {(Pio *)0x400E1000U, 1u << 26, 12u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D22
    {(Pio *)0x400E0E00U, 1u << 14, 11u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D23
    {(Pio *)0x400E0E00U, 1u << 15, 11u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D24
    {(Pio *)0x400E1400U, 1u << 0, 14u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},    // D25
    {(Pio *)0x400E1400U, 1u << 1, 14u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},    // D26
    {(Pio *)0x400E1400U, 1u << 2, 14u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},    // D27
    {(Pio *)0x400E1400U, 1u << 3, 14u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},    // D28
    {(Pio *)0x400E1400U, 1u << 6, 14u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},    // D29
    {(Pio *)0x400E1400U, 1u << 9, 14u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},    // D30
    {(Pio *)0x400E0E00U, 1u << 7, 11u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},    // D31
    {(Pio *)0x400E1400U, 1u << 10, 14u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D32
    {(Pio *)0x400E1200U, 1u << 1, 13u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},    // D33
    {(Pio *)0x400E1200U, 1u << 2, 13u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},    // D34
    {(Pio *)0x400E1200U, 1u << 3, 13u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},    // D35
    {(Pio *)0x400E1200U, 1u << 4, 13u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},    // D36
    {(Pio *)0x400E1200U, 1u << 5, 13u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},    // D37
    {(Pio *)0x400E1200U, 1u << 6, 13u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},    // D38
    {(Pio *)0x400E1200U, 1u << 7, 13u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},    // D39
    {(Pio *)0x400E1200U, 1u << 8, 13u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},    // D40
    {(Pio *)0x400E1200U, 1u << 9, 13u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},    // D41
    {(Pio *)0x400E0E00U, 1u << 19, 11u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D42
    {(Pio *)0x400E0E00U, 1u << 20, 11u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D43
    {(Pio *)0x400E1200U, 1u << 19, 13u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D44
    {(Pio *)0x400E1200U, 1u << 18, 13u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D45
    {(Pio *)0x400E1200U, 1u << 17, 13u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D46
    {(Pio *)0x400E1200U, 1u << 16, 13u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D47
    {(Pio *)0x400E1200U, 1u << 15, 13u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D48
    {(Pio *)0x400E1200U, 1u << 14, 13u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D49
    {(Pio *)0x400E1200U, 1u << 13, 13u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D50
    {(Pio *)0x400E1200U, 1u << 12, 13u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D51
    {(Pio *)0x400E1000U, 1u << 21, 12u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D52
    {(Pio *)0x400E1000U, 1u << 14, 12u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D53
    {(Pio *)0x400E0E00U, 1u << 16, 11u, PIO_INPUT, 0u, 0u, NO_ADC, ADC7, NOT_ON_PWM, NOT_ON_TIMER},     // D54
    {(Pio *)0x400E0E00U, 1u << 24, 11u, PIO_INPUT, 0u, 0u, NO_ADC, ADC6, NOT_ON_PWM, NOT_ON_TIMER},     // D55
    {(Pio *)0x400E0E00U, 1u << 23, 11u, PIO_INPUT, 0u, 0u, NO_ADC, ADC5, NOT_ON_PWM, NOT_ON_TIMER},     // D56
    {(Pio *)0x400E0E00U, 1u << 22, 11u, PIO_INPUT, 0u, 0u, NO_ADC, ADC4, NOT_ON_PWM, NOT_ON_TIMER},     // D57
    {(Pio *)0x400E0E00U, 1u << 6, 11u, PIO_INPUT, 0u, 0u, NO_ADC, ADC3, NOT_ON_PWM, NOT_ON_TIMER},      // D58
    {(Pio *)0x400E0E00U, 1u << 4, 11u, PIO_INPUT, 0u, 0u, NO_ADC, ADC2, NOT_ON_PWM, NOT_ON_TIMER},      // D59
    {(Pio *)0x400E0E00U, 1u << 3, 11u, PIO_INPUT, 0u, 0u, NO_ADC, ADC1, NOT_ON_PWM, NOT_ON_TIMER},      // D60
    {(Pio *)0x400E0E00U, 1u << 2, 11u, PIO_INPUT, 0u, 0u, NO_ADC, ADC0, NOT_ON_PWM, NOT_ON_TIMER},      // D61
    {(Pio *)0x400E1000U, 1u << 17, 12u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D62
    {(Pio *)0x400E1000U, 1u << 18, 12u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D63
    {(Pio *)0x400E1000U, 1u << 19, 12u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D64
    {(Pio *)0x400E1000U, 1u << 20, 12u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D65
    {(Pio *)0x400E1000U, 1u << 15, 12u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D66
    {(Pio *)0x400E1000U, 1u << 16, 12u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D67
    {(Pio *)0x400E0E00U, 1u << 1, 11u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},    // D68
    {(Pio *)0x400E0E00U, 1u << 0, 11u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},    // D69
    {(Pio *)0x400E0E00U, 1u << 17, 11u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D70
    {(Pio *)0x400E0E00U, 1u << 18, 11u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D71
    {(Pio *)0x400E1200U, 1u << 30, 13u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D72
    {(Pio *)0x400E0E00U, 1u << 21, 11u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D73
    {(Pio *)0x400E0E00U, 1u << 25, 11u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D74
    {(Pio *)0x400E0E00U, 1u << 26, 11u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D75
    {(Pio *)0x400E0E00U, 1u << 27, 11u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D76
    {(Pio *)0x400E0E00U, 1u << 28, 11u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D77
    {(Pio *)0x400E1000U, 1u << 23, 12u, PIO_INPUT, 0u, 0u, NO_ADC, NO_ADC, NOT_ON_PWM, NOT_ON_TIMER},   // D78
};

extern "C" {
uint32_t SystemCoreClock = 84000000u;

uint32_t pmc_enable_periph_clk(uint32_t id) {
    if (id < 32) reg(kPmcPcer0) = 1u << id;
    else reg(kPmcPcer1) = 1u << (id - 32);
    return 0;
}

uint32_t PIO_Configure(Pio *pio, const EPioType type, const uint32_t mask, const uint32_t attribute) {
    pio->PIO_IDR = mask;
    if (attribute & PIO_PULLUP) pio->PIO_PUER = mask;
    else pio->PIO_PUDR = mask;
    switch (type) {
    case PIO_PERIPH_A:
        pio->PIO_ABSR = pio->PIO_ABSR & ~mask;
        pio->PIO_PDR = mask;
        return 1;
    case PIO_PERIPH_B:
        pio->PIO_ABSR = pio->PIO_ABSR | mask;
        pio->PIO_PDR = mask;
        return 1;
    case PIO_INPUT:
        pio->PIO_IFDR = mask;
        pio->PIO_ODR = mask;
        pio->PIO_PER = mask;
        return 1;
    case PIO_OUTPUT_0:
        pio->PIO_CODR = mask;
        pio->PIO_OER = mask;
        pio->PIO_PER = mask;
        return 1;
    case PIO_OUTPUT_1:
        pio->PIO_SODR = mask;
        pio->PIO_OER = mask;
        pio->PIO_PER = mask;
        return 1;
    default: return 0;
    }
}

uint32_t adc_init(Adc *adc, const uint32_t mck, const uint32_t clock, const uint8_t) {
    adc->ADC_CR = 1u;                                                 // SWRST
    adc->ADC_MR = ((mck / (2u * clock)) & 0xFFu) << 8 | (8u << 16);   // PRESCAL, STARTUP
    return 0;
}
void adc_configure_timing(Adc *adc, const uint8_t tracking, const enum adc_settling_time_t settling,
                          const uint8_t transfer) {
    adc->ADC_MR = adc->ADC_MR | (static_cast<uint32_t>(transfer & 3u) << 28) | (static_cast<uint32_t>(settling) << 20) |
                  (static_cast<uint32_t>(tracking & 0xFu) << 24);
}
void adc_configure_trigger(Adc *adc, const enum adc_trigger_t, const uint8_t freerun) {
    adc->ADC_MR = (adc->ADC_MR & ~((1u << 7) | 0xFu)) | (freerun ? (1u << 7) : 0u);
}
void adc_enable_channel(Adc *adc, const enum adc_channel_num_t ch) { adc->ADC_CHER = 1u << ch; }
void adc_start(Adc *adc) { adc->ADC_CR = 2u; }

#include "wiring_digital.h"   // pinMode, digitalWrite, digitalRead (tests/arduino_stub)
void attachInterrupt(uint32_t pin, void (*callback)(void), uint32_t) {
    const PinDescription &d = g_APinDescription[pin];
    g_callbacks[kPinMap[pin].port][kPinMap[pin].bit] = callback;
    d.pPort->PIO_IER = d.ulPin;
    NVIC->ISER[0] = 0xFu << 11;   // PIOA..PIOD
}
uint32_t millis(void) { return g_ms; }

void PIOA_Handler(void) { dispatch(0); }
void PIOB_Handler(void) { dispatch(1); }
void PIOC_Handler(void) { dispatch(2); }
void PIOD_Handler(void) { dispatch(3); }
void UOTGHS_Handler(void) {}
void SysTick_Handler(void) {
    if (sysTickHook()) return;
    ++g_ms;
}
static void halt(void) {
    for (;;) {}
}
void NMI_Handler(void) __attribute__((weak, alias("halt")));
void HardFault_Handler(void) __attribute__((weak, alias("halt")));
void MemManage_Handler(void) __attribute__((weak, alias("halt")));
void BusFault_Handler(void) __attribute__((weak, alias("halt")));
void UsageFault_Handler(void) __attribute__((weak, alias("halt")));
void SVC_Handler(void) __attribute__((weak, alias("halt")));
void PendSV_Handler(void) __attribute__((weak, alias("halt")));
void DebugMon_Handler(void) __attribute__((weak, alias("halt")));
void Dummy_Handler(void) { halt(); }
}

// watchdog.cpp: assumes a 32.768 kHz slow clock (WDV = ms * 256 / 1000).
void watchdogEnable(uint32_t timeout) {
    timeout = timeout * 256u / 1000u;
    if (timeout == 0) timeout = 1;
    if (timeout > 0xFFFu) timeout = 0xFFFu;
    reg(kWdtMr) = timeout | (1u << 13) | (timeout << 16);   // WDV, WDRSTEN, WDD
}
void watchdogReset(void) { reg(kWdtCr) = 0xA5000001u; }
void watchdogDisable(void) { reg(kWdtMr) = 1u << 15; }
void watchdogSetup(void) __attribute__((weak));
void watchdogSetup(void) { watchdogDisable(); }
void initVariant() __attribute__((weak));
void initVariant() {}

// CDC shell: line state and configuration as the real core keeps them; one FIFO write per call.
void Serial_::begin(uint32_t) {}
int Serial_::available(void) { return static_cast<int>((512u + g_cdc_rx_head - g_cdc_rx_tail) % 512u); }
int Serial_::read(void) {
    if (g_cdc_rx_head == g_cdc_rx_tail) return -1;
    const uint8_t c = g_cdc_rx[g_cdc_rx_tail];
    g_cdc_rx_tail = (g_cdc_rx_tail + 1u) % 512u;
    return c;
}
int Serial_::availableForWrite(void) { return 511; }
size_t Serial_::write(const uint8_t *buffer, size_t size) {
    if (g_cdc_line_state == 0 || !g_usb_configuration) return 0;
    while (!(UOTGHS->UOTGHS_DEVEPTISR[CDC_TX] & UOTGHS_DEVEPTISR_TXINI)) {}
    for (size_t i = 0; i < size; ++i) kUsbFifo[i] = buffer[i];
    return size;
}
bool Serial_::dtr() { return g_cdc_line_state & 1u; }
Serial_::operator bool() { return g_cdc_line_state != 0; }
bool USBDevice_::configured() { return g_usb_configuration != 0; }
Serial_ SerialUSB;
USBDevice_ USBDevice;

// init(): SysTick at 1 ms (lowest priority), then main() as in the core.
extern "C" void init(void) {
    SysTick->LOAD = SystemCoreClock / 1000u - 1u;
    SysTick->VAL = 0;
    NVIC_SetPriority(SysTick_IRQn, 15);
    SysTick->CTRL = 7u;
    for (uint8_t p = 0; p < 4; ++p) port(p)->PIO_OWER = 0xFFFFFFFFu;
}

extern "C" {
extern uint32_t _etext, _sdata, _edata, _sbss, _ebss, _estack;
extern void (*__init_array_start[])(void);
extern void (*__init_array_end[])(void);
void Reset_Handler(void) {
    uint32_t *src = &_etext;
    for (uint32_t *dst = &_sdata; dst < &_edata;) *dst++ = *src++;
    for (uint32_t *dst = &_sbss; dst < &_ebss;) *dst++ = 0;
    for (void (**f)(void) = __init_array_start; f < __init_array_end; ++f) (*f)();
    watchdogSetup();
    init();
    initVariant();
    setup();
    for (;;) loop();
}

typedef void (*Vector)(void);
__attribute__((section(".isr_vector"), used)) const Vector g_vectors[16 + 45] = {
    reinterpret_cast<Vector>(&_estack), Reset_Handler, NMI_Handler, HardFault_Handler, MemManage_Handler,
    BusFault_Handler, UsageFault_Handler, 0, 0, 0, 0, SVC_Handler, DebugMon_Handler, 0, PendSV_Handler, SysTick_Handler,
    // IRQ 0..44: PIOA..D at 11..14, UOTGHS at 40, everything else the halt loop
    Dummy_Handler, Dummy_Handler, Dummy_Handler, Dummy_Handler, Dummy_Handler, Dummy_Handler, Dummy_Handler,
    Dummy_Handler, Dummy_Handler, Dummy_Handler, Dummy_Handler, PIOA_Handler, PIOB_Handler, PIOC_Handler, PIOD_Handler,
    Dummy_Handler, Dummy_Handler, Dummy_Handler, Dummy_Handler, Dummy_Handler, Dummy_Handler, Dummy_Handler,
    Dummy_Handler, Dummy_Handler, Dummy_Handler, Dummy_Handler, Dummy_Handler, Dummy_Handler, Dummy_Handler,
    Dummy_Handler, Dummy_Handler, Dummy_Handler, Dummy_Handler, Dummy_Handler, Dummy_Handler, Dummy_Handler,
    Dummy_Handler, Dummy_Handler, Dummy_Handler, Dummy_Handler, UOTGHS_Handler, Dummy_Handler, Dummy_Handler,
    Dummy_Handler, Dummy_Handler};
}
