// Stand-in for the subset of the Arduino SAM core (1.6.x, Arduino Due) that the edarm
// glue uses: declarations only, with the real names and signatures, so `make glue` turns a
// typo or a wrong argument in firmware/edarm_due into a CI failure. TEST-ONLY: never
// shipped, never linked into firmware. What it cannot prove: that the register values are
// right for the SAM3X, that pins/peripherals match the board, that anything runs.
#ifndef EDARM_ARDUINO_STUB_H
#define EDARM_ARDUINO_STUB_H

#include <stddef.h>
#include <stdint.h>

// ---------------------------------------------------------------- CMSIS core (subset)
typedef struct {
    volatile uint32_t CPUID, ICSR, VTOR, AIRCR, SCR, CCR;
} SCB_Type;
typedef struct {
    volatile uint32_t CTRL, CYCCNT;
} DWT_Type;
typedef struct {
    volatile uint32_t DHCSR, DCRSR, DCRDR, DEMCR;
} CoreDebug_Type;
typedef struct {
    volatile uint32_t CTRL, LOAD, VAL, CALIB;
} SysTick_Type;
extern SCB_Type stub_scb;
extern DWT_Type stub_dwt;
extern CoreDebug_Type stub_coredebug;
extern SysTick_Type stub_systick;
#define SCB (&stub_scb)
#define DWT (&stub_dwt)
#define CoreDebug (&stub_coredebug)
#define SysTick (&stub_systick)
#define SCB_ICSR_PENDSTSET_Msk (1UL << 26)
#define DWT_CTRL_CYCCNTENA_Msk (1UL << 0)
#define CoreDebug_DEMCR_TRCENA_Msk (1UL << 24)
extern uint32_t SystemCoreClock;
static inline uint32_t __get_PRIMASK(void) { return 0; }
static inline void __disable_irq(void) {}
static inline void __enable_irq(void) {}

// ---------------------------------------------------------------- SAM3X peripherals (subset)
typedef struct {
    volatile uint32_t PIO_PER, PIO_PDR, PIO_PSR, PIO_OER, PIO_ODR, PIO_OSR;
    volatile uint32_t PIO_SODR, PIO_CODR, PIO_ODSR, PIO_PDSR;
} Pio;
typedef struct {
    volatile uint32_t TC_CCR, TC_CMR, TC_SMMR, Reserved, TC_CV, TC_RA, TC_RB, TC_RC, TC_SR, TC_IER, TC_IDR, TC_IMR;
} TcChannel;
typedef struct {
    TcChannel TC_CHANNEL[3];
    volatile uint32_t TC_BCR, TC_BMR, TC_QIER, TC_QIDR, TC_QIMR, TC_QISR, TC_FMR, TC_WPMR;
} Tc;
typedef struct {
    volatile uint32_t ADC_CR, ADC_MR, ADC_SEQR1, ADC_SEQR2, ADC_CHER, ADC_CHDR, ADC_CHSR;
    volatile uint32_t ADC_LCDR, ADC_IER, ADC_IDR, ADC_IMR, ADC_ISR;
    volatile uint32_t ADC_CDR[16];
} Adc;
typedef struct { volatile uint32_t PWM_CLK, PWM_ENA, PWM_DIS, PWM_SR; } Pwm;
typedef struct { volatile uint32_t RSTC_CR, RSTC_SR, RSTC_MR; } Rstc;
typedef struct { volatile uint32_t TRNG_CR, TRNG_IER, TRNG_IDR, TRNG_IMR, TRNG_ISR, TRNG_ODATA; } Trng;

extern Pio stub_pioa, stub_piob, stub_pioc, stub_piod;
extern Tc stub_tc0, stub_tc2;
extern Adc stub_adc;
extern Pwm stub_pwm;
extern Rstc stub_rstc;
extern Trng stub_trng;
#define PIOA (&stub_pioa)
#define PIOB (&stub_piob)
#define PIOC (&stub_pioc)
#define PIOD (&stub_piod)
#define TC0 (&stub_tc0)
#define TC2 (&stub_tc2)
#define ADC (&stub_adc)
#define PWM (&stub_pwm)
#define RSTC (&stub_rstc)
#define TRNG (&stub_trng)

#define ID_PIOA 11
#define ID_PIOB 12
#define ID_PIOC 13
#define ID_PIOD 14
#define ID_TC0 27
#define ID_TC6 33
#define ID_ADC 37
#define ID_PWM 36
#define ID_TRNG 41

#define TC_CMR_TCCLKS_XC0 (0x5u << 0)
#define TC_CCR_CLKEN (0x1u << 0)
#define TC_CCR_SWTRG (0x1u << 2)
#define TC_BMR_QDEN (0x1u << 8)
#define TC_BMR_POSEN (0x1u << 9)
#define TC_BMR_EDGPHA (0x1u << 12)
#define TC_BMR_MAXFILT(value) ((0x3fu << 20) & ((uint32_t)(value) << 20))
#define TC_QISR_QERR (0x1u << 2)

#define PWM_CMR_CPRE_MCK (0x0u << 0)
#define PWM_CMR_CPOL (0x1u << 9)

#define RSTC_SR_RSTTYP_Pos 8
#define RSTC_SR_RSTTYP_Msk (0x7u << RSTC_SR_RSTTYP_Pos)

#define TRNG_CR_ENABLE (0x1u << 0)
#define TRNG_CR_KEY(value) ((0xffffffu << 8) & ((uint32_t)(value) << 8))
#define TRNG_ISR_DATRDY (0x1u << 0)

typedef enum _EPioType { PIO_NOT_A_PIN, PIO_PERIPH_A, PIO_PERIPH_B, PIO_INPUT, PIO_OUTPUT_0, PIO_OUTPUT_1 } EPioType;
#define PIO_DEFAULT (0u << 0)
typedef enum _EAnalogChannel { NO_ADC = -1, ADC0 = 0, ADC1, ADC2, ADC3, ADC4, ADC5, ADC6, ADC7 } EAnalogChannel;
typedef enum _EPWMChannel { NOT_ON_PWM = -1 } EPWMChannel;
typedef enum _ETCChannel { NOT_ON_TIMER = -1 } ETCChannel;
typedef struct _PinDescription {
    Pio *pPort;
    uint32_t ulPin;
    uint32_t ulPeripheralId;
    EPioType ulPinType;
    uint32_t ulPinConfiguration;
    uint32_t ulPinAttribute;
    EAnalogChannel ulAnalogChannel;
    EAnalogChannel ulADCChannelNumber;
    EPWMChannel ulPWMChannel;
    ETCChannel ulTCChannel;
} PinDescription;
extern const PinDescription g_APinDescription[];

#ifdef __cplusplus
extern "C" {
#endif
uint32_t pmc_enable_periph_clk(uint32_t ul_id);
uint32_t PIO_Configure(Pio *pPio, const EPioType dwType, const uint32_t dwMask, const uint32_t dwAttribute);
void PWMC_ConfigureChannel(Pwm *pPwm, uint32_t ul_channel, uint32_t prescaler, uint32_t alignment, uint32_t polarity);
void PWMC_SetPeriod(Pwm *pPwm, uint32_t ul_channel, uint16_t period);
void PWMC_SetDutyCycle(Pwm *pPwm, uint32_t ul_channel, uint16_t duty);
void PWMC_EnableChannel(Pwm *pPwm, uint32_t ul_channel);

enum adc_channel_num_t { ADC_CHANNEL_0 = 0, ADC_CHANNEL_1, ADC_CHANNEL_2, ADC_CHANNEL_3, ADC_CHANNEL_4, ADC_CHANNEL_5,
                         ADC_CHANNEL_6, ADC_CHANNEL_7, ADC_CHANNEL_8, ADC_CHANNEL_9, ADC_CHANNEL_10, ADC_CHANNEL_11,
                         ADC_CHANNEL_12, ADC_CHANNEL_13, ADC_CHANNEL_14, ADC_TEMPERATURE_SENSOR = 15 };
enum adc_settling_time_t { ADC_SETTLING_TIME_0 = 0, ADC_SETTLING_TIME_1, ADC_SETTLING_TIME_2, ADC_SETTLING_TIME_3 };
enum adc_trigger_t { ADC_TRIG_SW = 0 };
#define ADC_FREQ_MAX 20000000
#define ADC_STARTUP_FAST 12
uint32_t adc_init(Adc *p_adc, const uint32_t ul_mck, const uint32_t ul_adc_clock, const uint8_t uc_startup);
void adc_configure_timing(Adc *p_adc, const uint8_t uc_tracking, const enum adc_settling_time_t settling, const uint8_t uc_transfer);
void adc_configure_trigger(Adc *p_adc, const enum adc_trigger_t trigger, const uint8_t uc_freerun);
void adc_enable_channel(Adc *p_adc, const enum adc_channel_num_t adc_ch);
void adc_start(Adc *p_adc);

// Arduino API
#define HIGH 0x1
#define LOW 0x0
#define INPUT 0x0
#define OUTPUT 0x1
#define INPUT_PULLUP 0x2
#define CHANGE 2
void pinMode(uint32_t ulPin, uint32_t ulMode);
void digitalWrite(uint32_t ulPin, uint32_t ulVal);
int digitalRead(uint32_t ulPin);
void attachInterrupt(uint32_t pin, void (*callback)(void), uint32_t mode);
#define digitalPinToInterrupt(p) (p)
void noInterrupts(void);
void interrupts(void);
uint32_t millis(void);
#ifdef __cplusplus
}
#endif

#ifdef __cplusplus
// cores/arduino/watchdog.h (C++ linkage; main() calls watchdogSetup() before setup()).
void watchdogEnable(uint32_t timeout);
void watchdogReset(void);
void watchdogSetup(void);
#endif

#ifdef __cplusplus
// Native USB port (cores/arduino/USB/USBAPI.h, Serial_).
class Serial_ {
public:
    void begin(uint32_t baud_count);
    int available(void);
    int read(void);
    int availableForWrite(void);
    size_t write(const uint8_t *buffer, size_t size);
    bool dtr();
    operator bool();
};
extern Serial_ SerialUSB;
#endif

#endif
