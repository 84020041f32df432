// CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final xor), the
// integrity check of every protocol line (docs/protocol.md). Check value: "123456789" -> 0x29B1.
// Table-driven: a 160-byte line costs ~1.6 k cycles on the Cortex-M3 instead of ~6 k bitwise;
// the table lives in flash (const).
#ifndef EDARM_CRC16_H
#define EDARM_CRC16_H

#include <stddef.h>
#include <stdint.h>

namespace edarm {

static const uint16_t kCrc16Init = 0xFFFFu;

// One entry per high byte; defined in protocol.cpp so there is one copy in flash.
extern const uint16_t kCrc16Table[256];

inline uint16_t crc16Update(uint16_t crc, uint8_t byte) {
    return static_cast<uint16_t>((crc << 8) ^ kCrc16Table[((crc >> 8) ^ byte) & 0xFFu]);
}

inline uint16_t crc16(const uint8_t *data, size_t len, uint16_t crc = kCrc16Init) {
    // 32-bit accumulator: bits above 15 are garbage that never reaches bits 0-15, so the
    // per-byte truncation can wait until the end (one instruction per byte on the M3).
    uint32_t c = crc;
    for (size_t i = 0; i < len; ++i) c = (c << 8) ^ kCrc16Table[((c >> 8) ^ data[i]) & 0xFFu];
    return static_cast<uint16_t>(c);
}

} // namespace edarm
#endif
