// wiring_digital.c of the Arduino SAM core at register level, shared by the two stand-ins
// (arduino_fake.cpp for the host glue test, sam_image/sam_core.cpp for the Cortex-M3 image):
// pinMode configures the PIO through PIO_Configure (which disables the pin interrupt, so
// pinMode detaches it); digitalWrite sets / clears an output, and on an input switches its
// pull-up (PIO_OSR tells which); digitalRead samples PIO_PDSR.
// Not an ordinary header: it defines the three functions. Include it once, inside the
// includer's extern "C" block, after its PIO_Configure.
#ifndef EDARM_STUB_WIRING_DIGITAL_H
#define EDARM_STUB_WIRING_DIGITAL_H

void pinMode(uint32_t pin, uint32_t mode) {
    const PinDescription &d = g_APinDescription[pin];
    if (mode == OUTPUT) PIO_Configure(d.pPort, PIO_OUTPUT_0, d.ulPin, PIO_DEFAULT);
    else PIO_Configure(d.pPort, PIO_INPUT, d.ulPin, mode == INPUT_PULLUP ? PIO_PULLUP : PIO_DEFAULT);
}
void digitalWrite(uint32_t pin, uint32_t val) {
    const PinDescription &d = g_APinDescription[pin];
    if (d.pPort->PIO_OSR & d.ulPin) {
        if (val) d.pPort->PIO_SODR = d.ulPin;
        else d.pPort->PIO_CODR = d.ulPin;
    } else {
        if (val) d.pPort->PIO_PUER = d.ulPin;
        else d.pPort->PIO_PUDR = d.ulPin;
    }
}
int digitalRead(uint32_t pin) {
    const PinDescription &d = g_APinDescription[pin];
    return (d.pPort->PIO_PDSR & d.ulPin) ? HIGH : LOW;
}

#endif
