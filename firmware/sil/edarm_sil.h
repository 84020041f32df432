/* edarm SIL ABI: the firmware core behind plain C functions, so that a host process
 * (hil_sim, via ctypes) can own the clock. The same Board code runs here and on the Due;
 * only the glue differs. All structs are plain C, fixed-size, no pointers inside.
 *
 * Per control period the emulator:  edarm_sil_receive() the bytes that arrived from the
 * host during the period, edarm_sil_tick() once with the sensor readings, applies the
 * returned actuator commands to the plant, then edarm_sil_transmit() to drain replies.
 */
#ifndef EDARM_SIL_H
#define EDARM_SIL_H

#include <stddef.h>
#include <stdint.h>

#include "../core/generated/board_limits.h" /* EDARM_MAX_JOINTS, from protocol/protocol.toml */

#ifdef __cplusplus
extern "C" {
#endif

#define EDARM_SIL_ABI_VERSION 1
#define EDARM_SIL_MAX_JOINTS EDARM_MAX_JOINTS

/* Bridge output state. Shoot-through is not representable: each bridge is either
 * coasting (all switches off), braking (both low sides on) or driven with a signed duty. */
enum edarm_bridge_mode { EDARM_BRIDGE_COAST = 0, EDARM_BRIDGE_DRIVE = 1, EDARM_BRIDGE_BRAKE = 2 };

typedef struct {
    int32_t encoder_count[EDARM_SIL_MAX_JOINTS];    /* quadrature counter, motor shaft counts */
    uint16_t encoder_illegal[EDARM_SIL_MAX_JOINTS]; /* illegal A/B transitions since last tick */
    float current_a[EDARM_SIL_MAX_JOINTS];          /* shunt current magnitude, amperes */
    uint8_t limit_switch[EDARM_SIL_MAX_JOINTS];     /* 1 = switch closed (at the homing end) */
    uint8_t estop_input;                            /* 1 = hardware e-stop pressed */
    uint8_t host_connected;                         /* 1 = host has the port open (DTR) */
} edarm_sensors;

typedef struct {
    float duty[EDARM_SIL_MAX_JOINTS];   /* -1..1, sign = direction (DRIVE only) */
    uint8_t mode[EDARM_SIL_MAX_JOINTS]; /* enum edarm_bridge_mode */
} edarm_actuators;

typedef struct edarm_sil edarm_sil;

/* Reset cause codes, as reported in hello. */
enum edarm_reset_cause {
    EDARM_RESET_POWER_ON = 0,
    EDARM_RESET_WATCHDOG = 1,
    EDARM_RESET_SOFTWARE = 2,
    EDARM_RESET_USER = 3
};

int edarm_sil_abi_version(void);
edarm_sil *edarm_sil_create(uint32_t boot_id, uint8_t reset_cause); /* static storage, at most a few instances */
void edarm_sil_destroy(edarm_sil *sil);
void edarm_sil_tick(edarm_sil *sil, const edarm_sensors *in, edarm_actuators *out);
size_t edarm_sil_receive(edarm_sil *sil, const uint8_t *data, size_t len); /* returns bytes accepted (RX ring space) */
size_t edarm_sil_transmit(edarm_sil *sil, uint8_t *buf, size_t cap);       /* returns bytes written */
float edarm_sil_sample_period(void);
const char *edarm_sil_config_hash(void);
/* Debug / test visibility (not part of the board's protocol): a flat snapshot of one joint.
 * fields: 0 position, 1 reference, 2 drive applied, 3 z1, 4 z2, 5 z3, 6 fault bits, 7 controller,
 *         8 flags (JointFlag bits), 9 homing state, 10 board fault bits.
 * Fills min(nfields, 11) values and returns that count; -1 for a bad handle or joint.
 * Notes: host_connected must be 1 for any output to appear (TX is dropped while the port is
 * "closed", as on the Due). edarm_sil_create returns NULL once 8 instances exist or for a
 * reset cause above EDARM_RESET_USER. */
int edarm_sil_probe(const edarm_sil *sil, int joint, float *fields, int nfields);

/* Layout of the ABI structs, for bindings that mirror them (hil_sim/sil_abi.py checks every
 * field): struct `which` (0 edarm_sensors, 1 edarm_actuators), field `index` (0, 1, ...).
 * which = -1 describes the structs themselves (name, 0, sizeof). Returns 0, or -1 past the
 * last field / struct. */
int edarm_sil_layout(int which, int index, const char **name, size_t *offset, size_t *size);

#ifdef __cplusplus
}
#endif
#endif
