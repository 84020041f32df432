// Stand-in for the subset of the Arduino SAM core 1.6.12 (Arduino Due: cores/arduino,
// variants/arduino_due_x, libsam, its CMSIS V2.11 and the Atmel SAM3X8E device headers)
// that the edarm glue may use. TEST-ONLY: never shipped. Written from the core's documented
// behaviour and the SAM3X datasheet; every name here is listed with the real header that
// declares it in core_api.txt (tests/firmware/test_glue_api.py keeps the two in step, and
// fails when the glue uses a name the real core lacks).
//
// Two builds:
//  * __arm__ (the cross build and the full-image link): peripherals at their SAM3X8E
//    addresses, registers plain `volatile uint32_t`, CMSIS intrinsics as on the chip.
//  * host (the glue tests): every register is a StubReg whose reads and writes go to
//    the peripheral models in arduino_fake.cpp (double-buffered PWM duty, output override,
//    PIO filters, QDEC QISR read-clear, ...), so the tests see what the silicon would do.
//
// Facts this header deliberately mirrors (each one hid a defect before):
//  * CMSIS core_cm3.h V2.11 defines CoreDebug but NO DWT_Type / DWT / DWT_CTRL_* names:
//    the glue reaches DWT_CTRL (0xE0001000) and DWT_CYCCNT (0xE0001004) by address.
//  * interrupts() / noInterrupts() are macros for __enable_irq() / __disable_irq().
//  * Serial_::availableForWrite() always returns 511 (EPX_SIZE - 1), whatever the endpoint
//    holds; Serial_::write() waits for the endpoint without a timeout; dtr() is the last
//    SET_CONTROL_LINE_STATE and survives unplug and bus reset (USBDevice.configured() does not).
//  * PWMC_ConfigureChannel() writes PWM_CMR0 = 1 before configuring the requested channel and
//    asserts (newlib __assert_func -> fiprintf, malloc) on bad arguments.
#ifndef EDARM_ARDUINO_STUB_H
#define EDARM_ARDUINO_STUB_H

#include <stddef.h>
#include <stdint.h>

// ---------------------------------------------------------------- register type
#if defined(__arm__)
typedef volatile uint32_t RwReg;
typedef volatile uint32_t RoReg;
typedef volatile uint32_t WoReg;
#else
#ifdef __cplusplus
extern "C" {
#endif
struct StubReg;
uint32_t stub_register_read(const struct StubReg *reg);
void stub_register_write(struct StubReg *reg, uint32_t value);
#ifdef __cplusplus
}
#endif
// A 32-bit register whose every access is seen by the peripheral models (arduino_fake.cpp).
struct StubReg {
    uint32_t raw;
    operator uint32_t() const { return stub_register_read(this); }
    StubReg &operator=(uint32_t v) {
        stub_register_write(this, v);
        return *this;
    }
    StubReg &operator|=(uint32_t v) {
        stub_register_write(this, stub_register_read(this) | v);
        return *this;
    }
    StubReg &operator&=(uint32_t v) {
        stub_register_write(this, stub_register_read(this) & v);
        return *this;
    }
};
typedef StubReg RwReg;
typedef StubReg RoReg;
typedef StubReg WoReg;
#endif

#ifdef __cplusplus
extern "C" {
#endif

// ---------------------------------------------------------------- CMSIS core_cm3.h V2.11 (subset)
// clang-format off: register blocks laid out like the vendor headers they stand in for
typedef enum IRQn {
    NonMaskableInt_IRQn = -14, MemoryManagement_IRQn = -12, BusFault_IRQn = -11, UsageFault_IRQn = -10,
    SVCall_IRQn = -5, DebugMonitor_IRQn = -4, PendSV_IRQn = -2, SysTick_IRQn = -1,
    PIOA_IRQn = 11, PIOB_IRQn = 12, PIOC_IRQn = 13, PIOD_IRQn = 14, TC0_IRQn = 27, TC6_IRQn = 33,
    PWM_IRQn = 36, ADC_IRQn = 37, UOTGHS_IRQn = 40, TRNG_IRQn = 41
} IRQn_Type;
#define __NVIC_PRIO_BITS 4

typedef struct {
    RwReg ISER[8]; uint32_t RESERVED0[24];
    RwReg ICER[8]; uint32_t RSERVED1[24];
    RwReg ISPR[8]; uint32_t RESERVED2[24];
    RwReg ICPR[8]; uint32_t RESERVED3[24];
    RwReg IABR[8]; uint32_t RESERVED4[56];
    volatile uint8_t IP[240];
} NVIC_Type;
typedef struct {
    RoReg CPUID; RwReg ICSR; RwReg VTOR; RwReg AIRCR; RwReg SCR; RwReg CCR;
    volatile uint8_t SHP[12];
    RwReg SHCSR; RwReg CFSR; RwReg HFSR;
} SCB_Type;
typedef struct { RwReg CTRL; RwReg LOAD; RwReg VAL; RoReg CALIB; } SysTick_Type;
typedef struct { RwReg DHCSR; WoReg DCRSR; RwReg DCRDR; RwReg DEMCR; } CoreDebug_Type;
#define SCB_ICSR_PENDSTSET_Msk (1UL << 26)
#define CoreDebug_DEMCR_TRCENA_Msk (1UL << 24)

// ---------------------------------------------------------------- SAM3X8E device headers (subset)
typedef struct {
    RwReg PIO_PER; WoReg PIO_PDR; RoReg PIO_PSR; RoReg Reserved1[1];
    WoReg PIO_OER; WoReg PIO_ODR; RoReg PIO_OSR; RoReg Reserved2[1];
    WoReg PIO_IFER; WoReg PIO_IFDR; RoReg PIO_IFSR; RoReg Reserved3[1];
    WoReg PIO_SODR; WoReg PIO_CODR; RwReg PIO_ODSR; RoReg PIO_PDSR;
    WoReg PIO_IER; WoReg PIO_IDR; RoReg PIO_IMR; RoReg PIO_ISR;
    WoReg PIO_MDER; WoReg PIO_MDDR; RoReg PIO_MDSR; RoReg Reserved4[1];
    WoReg PIO_PUDR; WoReg PIO_PUER; RoReg PIO_PUSR; RoReg Reserved5[1];
    RwReg PIO_ABSR; RoReg Reserved6[3];
    WoReg PIO_SCIFSR; WoReg PIO_DIFSR; RoReg PIO_IFDGSR; RwReg PIO_SCDR; RoReg Reserved7[4];
    WoReg PIO_OWER; WoReg PIO_OWDR; RoReg PIO_OWSR;
} Pio;
#define PIO_SCDR_DIV_Pos 0
#define PIO_SCDR_DIV_Msk (0x3fffu << PIO_SCDR_DIV_Pos)
#define PIO_SCDR_DIV(value) ((PIO_SCDR_DIV_Msk & ((value) << PIO_SCDR_DIV_Pos)))

typedef struct {
    WoReg TC_CCR; RwReg TC_CMR; RwReg TC_SMMR; RoReg Reserved1[1]; RoReg TC_CV; RwReg TC_RA; RwReg TC_RB;
    RwReg TC_RC; RoReg TC_SR; WoReg TC_IER; WoReg TC_IDR; RoReg TC_IMR; RoReg Reserved2[4];
} TcChannel;
typedef struct {
    TcChannel TC_CHANNEL[3];
    WoReg TC_BCR; RwReg TC_BMR; WoReg TC_QIER; WoReg TC_QIDR; RoReg TC_QIMR; RoReg TC_QISR;
} Tc;
#define TC_CMR_TCCLKS_XC0 (0x5u << 0)
#define TC_CCR_CLKEN (0x1u << 0)
#define TC_CCR_SWTRG (0x1u << 2)
#define TC_BMR_QDEN (0x1u << 8)
#define TC_BMR_POSEN (0x1u << 9)
#define TC_BMR_EDGPHA (0x1u << 12)
#define TC_BMR_FILTER (0x1u << 19)
#define TC_BMR_MAXFILT_Pos 20
#define TC_BMR_MAXFILT_Msk (0x3fu << TC_BMR_MAXFILT_Pos)
#define TC_BMR_MAXFILT(value) ((TC_BMR_MAXFILT_Msk & ((value) << TC_BMR_MAXFILT_Pos)))
#define TC_QISR_QERR (0x1u << 2)

typedef struct {
    WoReg ADC_CR; RwReg ADC_MR; RwReg ADC_SEQR1; RwReg ADC_SEQR2; WoReg ADC_CHER; WoReg ADC_CHDR; RoReg ADC_CHSR;
    RoReg Reserved1[1]; RoReg ADC_LCDR; WoReg ADC_IER; WoReg ADC_IDR; RoReg ADC_IMR; RoReg ADC_ISR;
    RoReg Reserved2[2]; RoReg ADC_OVER; RwReg ADC_EMR; RwReg ADC_CWR; RwReg ADC_CGR; RwReg ADC_COR;
    RoReg ADC_CDR[16];
} Adc;

typedef struct {
    RwReg PWM_CMR; RwReg PWM_CDTY; RwReg PWM_CDTYUPD; RwReg PWM_CPRD; RwReg PWM_CPRDUPD; RoReg PWM_CCNT;
    RwReg PWM_DT; RwReg PWM_DTUPD;
} PwmCh_num;
typedef struct {
    RwReg PWM_CLK; WoReg PWM_ENA; WoReg PWM_DIS; RoReg PWM_SR;
    WoReg PWM_IER1; WoReg PWM_IDR1; RoReg PWM_IMR1; RoReg PWM_ISR1;
    RwReg PWM_SCM; RoReg Reserved1[1]; RwReg PWM_SCUC; RwReg PWM_SCUP; WoReg PWM_SCUPUPD;
    WoReg PWM_IER2; WoReg PWM_IDR2; RoReg PWM_IMR2; RoReg PWM_ISR2;
    RwReg PWM_OOV; RwReg PWM_OS; WoReg PWM_OSS; WoReg PWM_OSC; WoReg PWM_OSSUPD; WoReg PWM_OSCUPD;
    RwReg PWM_FMR; RoReg PWM_FSR; WoReg PWM_FCR; RwReg PWM_FPV; RwReg PWM_FPE1; RwReg PWM_FPE2;
    RoReg Reserved2[2]; RwReg PWM_ELMR[2]; RoReg Reserved3[11]; RwReg PWM_SMMR; RoReg Reserved4[12];
    WoReg PWM_WPCR; RoReg PWM_WPSR; RoReg Reserved5[7]; RwReg PWM_TPR; RwReg PWM_TCR; RoReg Reserved6[2];
    RwReg PWM_TNPR; RwReg PWM_TNCR; WoReg PWM_PTCR; RoReg PWM_PTSR; RoReg Reserved7[2];
    RwReg PWM_CMP[32]; RoReg Reserved8[20];
    PwmCh_num PWM_CH_NUM[8];
} Pwm;
#define PWM_CMR_CPRE_MCK (0x0u << 0)
#define PWM_CMR_CALG (0x1u << 8)
#define PWM_CMR_CPOL (0x1u << 9)

typedef struct { WoReg RSTC_CR; RoReg RSTC_SR; RwReg RSTC_MR; } Rstc;
#define RSTC_SR_RSTTYP_Pos 8
#define RSTC_SR_RSTTYP_Msk (0x7u << RSTC_SR_RSTTYP_Pos)

typedef struct { WoReg TRNG_CR; RoReg Reserved1[3]; WoReg TRNG_IER; WoReg TRNG_IDR; RoReg TRNG_IMR; RoReg TRNG_ISR;
                 RoReg Reserved2[12]; RoReg TRNG_ODATA; } Trng;
#define TRNG_CR_ENABLE (0x1u << 0)
#define TRNG_CR_KEY(value) ((0xffffffu << 8) & ((uint32_t)(value) << 8))
#define TRNG_ISR_DATRDY (0x1u << 0)

// USB OTG HS controller: only the device endpoint status the glue polls (offset 0x130).
typedef struct { RoReg Reserved1[76]; RoReg UOTGHS_DEVEPTISR[10]; } Uotghs;
#define UOTGHS_DEVEPTISR_TXINI (0x1u << 0)   // IN bank free: UDD_Send would not wait
// clang-format on

#define ID_PIOA 11
#define ID_PIOB 12
#define ID_PIOC 13
#define ID_PIOD 14
#define ID_TC0 27
#define ID_TC6 33
#define ID_PWM 36
#define ID_ADC 37
#define ID_TRNG 41
#define ID_UOTGHS 40

#if defined(__arm__)
#define SCB ((SCB_Type *)0xE000ED00UL)
#define SysTick ((SysTick_Type *)0xE000E010UL)
#define NVIC ((NVIC_Type *)0xE000E100UL)
#define CoreDebug ((CoreDebug_Type *)0xE000EDF0UL)
#define PWM ((Pwm *)0x40094000U)
#define TC0 ((Tc *)0x40080000U)
#define TC2 ((Tc *)0x40088000U)
#define ADC ((Adc *)0x400C0000U)
#define TRNG ((Trng *)0x400BC000U)
#define RSTC ((Rstc *)0x400E1A00U)
#define PIOA ((Pio *)0x400E0E00U)
#define PIOB ((Pio *)0x400E1000U)
#define PIOC ((Pio *)0x400E1200U)
#define PIOD ((Pio *)0x400E1400U)
#define UOTGHS ((Uotghs *)0x400AC000U)
static inline void __disable_irq(void) { __asm volatile("cpsid i" ::: "memory"); }
static inline void __enable_irq(void) { __asm volatile("cpsie i" ::: "memory"); }
#else
extern SCB_Type stub_scb;
extern SysTick_Type stub_systick;
extern NVIC_Type stub_nvic;
extern CoreDebug_Type stub_coredebug;
extern Pwm stub_pwm;
extern Tc stub_tc0, stub_tc2;
extern Adc stub_adc;
extern Trng stub_trng;
extern Rstc stub_rstc;
extern Pio stub_pioa, stub_piob, stub_pioc, stub_piod;
extern Uotghs stub_uotghs;
#define SCB (&stub_scb)
#define SysTick (&stub_systick)
#define NVIC (&stub_nvic)
#define CoreDebug (&stub_coredebug)
#define PWM (&stub_pwm)
#define TC0 (&stub_tc0)
#define TC2 (&stub_tc2)
#define ADC (&stub_adc)
#define TRNG (&stub_trng)
#define RSTC (&stub_rstc)
#define PIOA (&stub_pioa)
#define PIOB (&stub_piob)
#define PIOC (&stub_pioc)
#define PIOD (&stub_piod)
#define UOTGHS (&stub_uotghs)
void __disable_irq(void);
void __enable_irq(void);
// Test seam (no such name in the real core): the glue's by-address access to core
// registers that CMSIS V2.11 does not define (DWT) lands in the fake's register file.
RwReg *stub_core_register(uint32_t address);
#define EDARM_CORE_REGISTER(address) (*stub_core_register(address))
#endif

// CMSIS V2.11 NVIC_SetPriority: system handlers in SCB->SHP, device IRQs in NVIC->IP.
static inline void NVIC_SetPriority(IRQn_Type IRQn, uint32_t priority) {
    if ((int32_t)IRQn < 0)
        SCB->SHP[((uint32_t)(IRQn) & 0xF) - 4] = (uint8_t)((priority << (8 - __NVIC_PRIO_BITS)) & 0xff);
    else NVIC->IP[(uint32_t)(IRQn)] = (uint8_t)((priority << (8 - __NVIC_PRIO_BITS)) & 0xff);
}
static inline uint32_t NVIC_GetPriority(IRQn_Type IRQn) {
    if ((int32_t)IRQn < 0) return (uint32_t)(SCB->SHP[((uint32_t)(IRQn) & 0xF) - 4] >> (8 - __NVIC_PRIO_BITS));
    return (uint32_t)(NVIC->IP[(uint32_t)(IRQn)] >> (8 - __NVIC_PRIO_BITS));
}
extern uint32_t SystemCoreClock;

// Cortex-M3 exception handlers (weak aliases of a halt loop in cortex_handlers.c).
void NMI_Handler(void);
void HardFault_Handler(void);
void MemManage_Handler(void);
void BusFault_Handler(void);
void UsageFault_Handler(void);

// ---------------------------------------------------------------- variant.h / libsam (subset)
typedef enum _EPioType { PIO_NOT_A_PIN, PIO_PERIPH_A, PIO_PERIPH_B, PIO_INPUT, PIO_OUTPUT_0, PIO_OUTPUT_1 } EPioType;
#define PIO_DEFAULT (0u << 0)
#define PIO_PULLUP (1u << 0)
typedef enum _EAnalogChannel {
    NO_ADC = -1,
    ADC0 = 0,
    ADC1,
    ADC2,
    ADC3,
    ADC4,
    ADC5,
    ADC6,
    ADC7,
    ADC8,
    ADC9,
    ADC10,
    ADC11,
    ADC12,
    ADC13,
    ADC14,
    ADC15
} EAnalogChannel;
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

uint32_t pmc_enable_periph_clk(uint32_t ul_id);
uint32_t PIO_Configure(Pio *pPio, const EPioType dwType, const uint32_t dwMask, const uint32_t dwAttribute);
// libsam pwmc.c: present in the core, NOT used by the glue (see the header comment).
void PWMC_ConfigureChannel(Pwm *pPwm, uint32_t ul_channel, uint32_t prescaler, uint32_t alignment, uint32_t polarity);
void PWMC_SetPeriod(Pwm *pPwm, uint32_t ul_channel, uint16_t period);
void PWMC_SetDutyCycle(Pwm *pPwm, uint32_t ul_channel, uint16_t duty);
void PWMC_EnableChannel(Pwm *pPwm, uint32_t ul_channel);

enum adc_channel_num_t {
    ADC_CHANNEL_0 = 0,
    ADC_CHANNEL_1,
    ADC_CHANNEL_2,
    ADC_CHANNEL_3,
    ADC_CHANNEL_4,
    ADC_CHANNEL_5,
    ADC_CHANNEL_6,
    ADC_CHANNEL_7,
    ADC_CHANNEL_8,
    ADC_CHANNEL_9,
    ADC_CHANNEL_10,
    ADC_CHANNEL_11,
    ADC_CHANNEL_12,
    ADC_CHANNEL_13,
    ADC_CHANNEL_14,
    ADC_TEMPERATURE_SENSOR = 15
};
enum adc_settling_time_t { ADC_SETTLING_TIME_0 = 0, ADC_SETTLING_TIME_1, ADC_SETTLING_TIME_2, ADC_SETTLING_TIME_3 };
enum adc_trigger_t { ADC_TRIG_SW = 0 };
#define ADC_FREQ_MAX 20000000
#define ADC_STARTUP_FAST 12
uint32_t adc_init(Adc *p_adc, const uint32_t ul_mck, const uint32_t ul_adc_clock, const uint8_t uc_startup);
void adc_configure_timing(Adc *p_adc, const uint8_t uc_tracking, const enum adc_settling_time_t settling,
                          const uint8_t uc_transfer);
void adc_configure_trigger(Adc *p_adc, const enum adc_trigger_t trigger, const uint8_t uc_freerun);
void adc_enable_channel(Adc *p_adc, const enum adc_channel_num_t adc_ch);
void adc_start(Adc *p_adc);

// ---------------------------------------------------------------- Arduino API (wiring*.h, WInterrupts.h)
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
#define interrupts() __enable_irq()
#define noInterrupts() __disable_irq()
uint32_t millis(void);

#ifdef __cplusplus
}
#endif

// cores/arduino/USB/USBDesc.h: the CDC data IN endpoint.
#define CDC_ENDPOINT_IN 3
#define CDC_TX CDC_ENDPOINT_IN

#ifdef __cplusplus
// cores/arduino/watchdog.h (C++ linkage; main() calls watchdogSetup() before init()).
// watchdogEnable(ms) assumes a 32.768 kHz slow clock: WDV = ms * 256 / 1000 (12 bits),
// WDD = WDV, WDRSTEN. The core never starts the crystal, so the slow clock is the RC
// oscillator (20..44 kHz on the SAM3X): the real timeout is WDV * 128 / f_RC.
void watchdogEnable(uint32_t timeout);
void watchdogReset(void);
void watchdogSetup(void);

// Native USB port (cores/arduino/USB/USBAPI.h, CDC.cpp, USBCore.cpp).
class Serial_ {
public:
    void begin(uint32_t baud_count);
    int available(void);
    int read(void);
    int availableForWrite(void);   // always EPX_SIZE - 1 = 511 on this core
    size_t write(const uint8_t *buffer, size_t size);
    bool dtr();
    operator bool();
};
extern Serial_ SerialUSB;
class USBDevice_ {
public:
    bool configured();   // false from a bus reset until the host's SET_CONFIGURATION
};
extern USBDevice_ USBDevice;
#endif

#endif
