// CRC-32/ISO-HDLC (the zlib / Ethernet CRC: reflected polynomial 0xEDB88320, register
// initialised to 0xFFFFFFFF, final xor 0xFFFFFFFF), the integrity check of every protocol
// line (docs/protocol.md). Check value: "123456789" -> 0xCBF43926 (Python zlib.crc32).
//
// Byte table: 256 x 4 bytes in flash (const), one lookup per byte. A 16-entry nibble table
// would save ~1 KB of flash (of 512 KB) but costs two lookups per byte: +2 800 Cortex-M3
// instructions (~50 us) per status / telemetry line inside the 1 kHz tick
// (tests/protocol/bench_protocol_m3.py), and the tick's time is the scarcer budget.
// The running register is kept un-inverted while a line is written (crc32Update); the CRC
// on the wire is crc32Final(register).
#ifndef EDARM_CRC32_H
#define EDARM_CRC32_H

#include <stddef.h>
#include <stdint.h>

namespace edarm {

static const uint32_t kCrc32Init = 0xFFFFFFFFu;

// kCrc32Table[n] = the register after 8 shifts of n (reflected); defined in protocol_wire.cpp so
// there is one copy in flash (firmware/tests/test_protocol.cpp checks it bit by bit).
extern const uint32_t kCrc32Table[256];

inline uint32_t crc32Update(uint32_t reg, uint8_t byte) { return (reg >> 8) ^ kCrc32Table[(reg ^ byte) & 0xFFu]; }

inline uint32_t crc32Final(uint32_t reg) { return reg ^ 0xFFFFFFFFu; }

inline uint32_t crc32(const uint8_t *data, size_t len) {
    uint32_t reg = kCrc32Init;
    for (size_t i = 0; i < len; ++i) reg = crc32Update(reg, data[i]);
    return crc32Final(reg);
}

}   // namespace edarm
#endif
