// SIL build: the firmware's Board behind the C ABI of edarm_sil.h, so the emulator runs
// the very code the Due runs. Only the glue differs: here the caller owns the clock and
// the byte streams; like the Due glue, TX is dropped while the host has the port closed.
#include "edarm_sil.h"

#include <atomic>
#include <new>

#include "../core/board.h"

struct edarm_sil {
    edarm::Board board;
    edarm_sil(uint32_t boot_id, uint8_t cause) : board(boot_id, static_cast<edarm::ResetCause>(cause)) {}
};

namespace {

const int kMaxInstances = 8;   // static storage: no heap, like the firmware

struct Slot {
    bool used;
    alignas(edarm_sil) unsigned char storage[sizeof(edarm_sil)];
};
Slot g_slots[kMaxInstances];
std::atomic_flag g_slots_lock = ATOMIC_FLAG_INIT;   // create/destroy may come from several threads

struct SlotsLock {
    SlotsLock() {
        while (g_slots_lock.test_and_set(std::memory_order_acquire)) {}
    }
    ~SlotsLock() { g_slots_lock.clear(std::memory_order_release); }
};

}   // namespace

extern "C" {

int edarm_sil_abi_version(void) { return EDARM_SIL_ABI_VERSION; }

edarm_sil *edarm_sil_create(uint32_t boot_id, uint8_t reset_cause) {
    if (reset_cause > EDARM_RESET_USER) return 0;
    SlotsLock lock;
    for (int i = 0; i < kMaxInstances; ++i) {
        if (!g_slots[i].used) {
            g_slots[i].used = true;
            edarm_sil *sil = new (g_slots[i].storage) edarm_sil(boot_id, reset_cause);
            // At power-up no host can be listening yet (USB not enumerated), so the Due
            // glue drops what the board queued at boot; the hello comes when a host opens
            // the port (first tick with host_connected = 1).
            sil->board.txRing().discard();
            return sil;
        }
    }
    return 0;   // all slots taken: destroy one first
}

void edarm_sil_destroy(edarm_sil *sil) {
    if (!sil) return;
    SlotsLock lock;
    for (int i = 0; i < kMaxInstances; ++i) {
        if (g_slots[i].used && reinterpret_cast<edarm_sil *>(g_slots[i].storage) == sil) {
            sil->~edarm_sil();
            g_slots[i].used = false;
            return;
        }
    }
}

void edarm_sil_tick(edarm_sil *sil, const edarm_sensors *in, edarm_actuators *out) {
    if (!sil || !in || !out) return;
    edarm::BoardInputs bi;
    for (int j = 0; j < EDARM_SIL_MAX_JOINTS; ++j) {
        bi.encoder_count[j] = in->encoder_count[j];
        bi.encoder_illegal[j] = in->encoder_illegal[j];
        bi.current_ma[j] = edarm::milliamps(in->current_a[j]);   // the board's integer input
        bi.limit_switch[j] = in->limit_switch[j] != 0;
    }
    bi.estop_input = in->estop_input != 0;
    bi.host_connected = in->host_connected != 0;
    edarm::BoardOutputs bo;
    sil->board.tick(bi, bo);
    for (int j = 0; j < EDARM_SIL_MAX_JOINTS; ++j) {
        out->mode[j] = static_cast<uint8_t>(bo.bridge[j].mode());
        out->duty[j] = bo.bridge[j].duty();
    }
    // The Due glue discards TX while no host listens; so does the SIL.
    if (!bi.host_connected) sil->board.txRing().discard();
}

size_t edarm_sil_receive(edarm_sil *sil, const uint8_t *data, size_t len) {
    if (!sil || !data) return 0;
    return sil->board.rxRing().pushSome(data, len);
}

size_t edarm_sil_transmit(edarm_sil *sil, uint8_t *buf, size_t cap) {
    if (!sil || !buf) return 0;
    return sil->board.txRing().popSome(buf, cap);
}

float edarm_sil_sample_period(void) { return edarm::gains::kSamplePeriodS; }

const char *edarm_sil_config_hash(void) { return EDARM_CONFIG_HASH; }

int edarm_sil_probe(const edarm_sil *sil, int joint, float *fields, int nfields) {
    if (!sil || !fields || joint < 0 || joint >= edarm::gains::kJointCount) return -1;
    const edarm::Board &b = sil->board;
    const uint8_t j = static_cast<uint8_t>(joint);
    edarm::BoardStatus st;
    b.status(st);
    const float *z = b.controller(j).estimate();
    const float values[] = {
        static_cast<float>(b.position(j)),
        b.reference(j),
        b.appliedDrive(j),
        z[0],
        z[1],
        z[2],
        static_cast<float>(st.joint[j].faults),
        static_cast<float>(static_cast<uint8_t>(b.controller(j).kind())),
        static_cast<float>(st.joint[j].flags),
        static_cast<float>(static_cast<uint8_t>(st.joint[j].homing)),
        static_cast<float>(st.faults),
    };
    const int count = static_cast<int>(sizeof(values) / sizeof(values[0]));
    const int n = nfields < count ? nfields : count;
    for (int i = 0; i < n; ++i) fields[i] = values[i];
    return n;
}

}   // extern "C"

namespace {

struct FieldInfo {
    const char *name;
    size_t offset;
    size_t size;
};

#define EDARM_SIL_FIELD(T, f) {#f, offsetof(T, f), sizeof(static_cast<T *>(0)->f)}
const FieldInfo kSensorFields[] = {
    EDARM_SIL_FIELD(edarm_sensors, encoder_count), EDARM_SIL_FIELD(edarm_sensors, encoder_illegal),
    EDARM_SIL_FIELD(edarm_sensors, current_a),     EDARM_SIL_FIELD(edarm_sensors, limit_switch),
    EDARM_SIL_FIELD(edarm_sensors, estop_input),   EDARM_SIL_FIELD(edarm_sensors, host_connected),
};
const FieldInfo kActuatorFields[] = {
    EDARM_SIL_FIELD(edarm_actuators, duty),
    EDARM_SIL_FIELD(edarm_actuators, mode),
};
#undef EDARM_SIL_FIELD
const FieldInfo kStructs[] = {
    {"edarm_sensors", 0, sizeof(edarm_sensors)},
    {"edarm_actuators", 0, sizeof(edarm_actuators)},
};

template <size_t N>
int describe(const FieldInfo (&table)[N], int index, const char **name, size_t *offset, size_t *size) {
    if (index < 0 || static_cast<size_t>(index) >= N) return -1;
    if (name) *name = table[index].name;
    if (offset) *offset = table[index].offset;
    if (size) *size = table[index].size;
    return 0;
}

}   // namespace

extern "C" {

int edarm_sil_layout(int which, int index, const char **name, size_t *offset, size_t *size) {
    switch (which) {
    case -1: return describe(kStructs, index, name, offset, size);
    case 0: return describe(kSensorFields, index, name, offset, size);
    case 1: return describe(kActuatorFields, index, name, offset, size);
    default: return -1;
    }
}

}   // extern "C"
