// Batch replay of the fixed-point controller (controller_q.cpp) for the bit-exact tests
// (tests/firmware/test_firmware_fixed_point.py): the same file is built natively as a shared
// library (ctypes) and for the Cortex-M3 (Unicorn). The script writes q_gains, q_in and q_n,
// calls q_run, and compares q_out with the Python model (edarm_codegen.fixed_point) exactly.
#include <new>

#include "../core/controller_q.h"
#include "../core/fixed_point.h"

using namespace edarm;

namespace {
const int kJoints = 2;
const int kBatch = 256;
alignas(JointControllerQ) unsigned char g_storage[kJoints][sizeof(JointControllerQ)];
JointControllerQ *g_ctl[kJoints];
}   // namespace

extern "C" {
struct QTickIn {
    int32_t joint, event, r, y, r_dot, r_ddot;
};   // event: 0 none 1 adrc 2 pd 3 off 4 reset
struct QTickOut {
    int32_t u, z0, z1, z2, z_base, x0, x1, x2;
    uint32_t flags;
};   // flags: 1 saturated, 2 holding, 4 shaping done

__attribute__((visibility("default"))) gains::QJointGains q_gains[kJoints];
__attribute__((visibility("default"))) QTickIn q_in[kBatch];
__attribute__((visibility("default"))) QTickOut q_out[kBatch];
__attribute__((visibility("default"))) uint32_t q_n;
__attribute__((visibility("default"))) float q_pd[3];   // kp, td, T for q_set_pd
__attribute__((visibility("default"))) int32_t q_pd_joint, q_pd_ok;

__attribute__((visibility("default"))) void q_init(void) {
    for (int j = 0; j < kJoints; ++j) {
        g_ctl[j] = new (g_storage[j]) JointControllerQ();
        g_ctl[j]->configure(q_gains[j]);
    }
}

__attribute__((visibility("default"))) void q_set_pd(void) {
    q_pd_ok = g_ctl[q_pd_joint]->setPdGains(q_pd[0], q_pd[1], q_pd[2]) ? 1 : 0;
}

__attribute__((visibility("default"))) void q_run(void) {
    for (uint32_t i = 0; i < q_n && i < static_cast<uint32_t>(kBatch); ++i) {
        const QTickIn &in = q_in[i];
        JointControllerQ &c = *g_ctl[in.joint];
        switch (in.event) {
        case 1: c.select(ControllerKind::Adrc, in.r, in.y); break;
        case 2: c.select(ControllerKind::Pd, in.r, in.y); break;
        case 3: c.select(ControllerKind::Off, in.r, in.y); break;
        case 4: c.resetObserver(in.y); break;
        default: break;
        }
        const int32_t u = c.compute(in.r, in.y, in.r_dot, in.r_ddot);
        QTickOut &o = q_out[i];
        o.u = u;
        o.z0 = c.estimateQ()[0];
        o.z1 = c.estimateQ()[1];
        o.z2 = c.estimateQ()[2];
        o.z_base = c.estimateBase();
        o.flags = (c.saturated() ? 1u : 0u) | (c.holding() ? 2u : 0u) | (c.shapingDone() ? 4u : 0u);
        c.commit(u, in.y);
        o.x0 = c.stateQ()[0];
        o.x1 = c.stateQ()[1];
        o.x2 = c.stateQ()[2];
    }
}

// fx::isqrt64 over a batch (q_sqrt_in -> q_sqrt_out), for its exactness test.
__attribute__((visibility("default"))) uint64_t q_sqrt_in[kBatch];
__attribute__((visibility("default"))) uint32_t q_sqrt_out[kBatch];
__attribute__((visibility("default"))) void q_sqrt(void) {
    for (uint32_t i = 0; i < q_n && i < static_cast<uint32_t>(kBatch); ++i) q_sqrt_out[i] = fx::isqrt64(q_sqrt_in[i]);
}

void q_entry(void) {   // keeps every entry point in the M3 image
    q_init();
    q_set_pd();
    q_run();
    q_sqrt();
}
}
