/* ED-7220C plant for the edarm emulator: the shared types. The code is split by job:
 *   plant_model.c   dynamics: motors, gears, friction, backlash, arm rigid body, sensors
 *   plant_link.c    USB pacing of the host <-> board byte streams
 *   plant_runner.c  the lockstep runner (sensors -> SIL tick -> plant), the CSV log,
 *                   open-loop experiments
 *   plant_layout.c  struct layout tables for the Python binding
 * Plain C99, built by hil_sim/native_build.py with the system cc.
 *
 * Units inside: SI (rad, m, s, N·m, A, V). Joint positions are stored in joint units
 * (rad, or m for the gripper); "config counts" are the robot TOML's encoder frame.
 * Model equations are written out in docs/emulator.md; the struct layouts are mirrored by
 * hil_sim/sil_abi.py (ctypes), which checks every field against plant_layout() at load time.
 */
#ifndef EDARM_PLANT_H
#define EDARM_PLANT_H

#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "edarm_sil.h"

#if defined(__SSE__) || defined(__x86_64__)
#include <xmmintrin.h>
#define PLANT_HAVE_MXCSR 1
#endif

#define PJ EDARM_SIL_MAX_JOINTS
#define PLANT_ABI 4
#define PLANT_PI 3.14159265358979323846

enum { ROLE_INDEPENDENT = 0, ROLE_BASE = 1, ROLE_SHOULDER = 2, ROLE_ELBOW = 3, ROLE_WRIST_PITCH = 4 };

typedef struct {
    int32_t role;           /* ROLE_* */
    int32_t linear;         /* 1: joint unit is m (gripper), else rad */
    double counts_per_unit; /* encoder counts per rad (or m), sign included */
    double unit_at_count0;  /* joint position (rad or m) at config count 0 */
    double wiring_sign;     /* +1/-1: direction of motion for a positive duty */
    double gear_ratio;      /* motor rad per joint unit (> 0) */
    double resistance_ohm;
    double kt_nm_per_a;                    /* = Ke in V·s/rad */
    double rotor_inertia;                  /* kg m^2, motor side (rotor + first gear stages) */
    double coulomb_nm;                     /* motor side */
    double stiction_nm;                    /* motor side, >= coulomb */
    double viscous_nm_s;                   /* motor side, N·m per rad/s */
    double load_coulomb;                   /* gear friction per N·m of joint gravity load (moving) */
    double load_stiction;                  /* same, at rest */
    double joint_inertia;                  /* constant joint-side inertia (kg m^2, or kg if linear) */
    double stop_lo_counts, stop_hi_counts; /* hard stops, config counts */
    double switch_counts;                  /* limit switch edge, config counts */
    int32_t switch_dir;                    /* -1: closed at or below switch_counts; +1: at or above; 0 none */
    double switch_hysteresis_counts;
    double start_counts; /* where the arm rests at power-up, config counts */
    /* Fidelity options (0 = off; docs/emulator.md "Fidelity options"). */
    double counts_per_rev;       /* encoder counts per motor revolution (edge error pattern period) */
    double backlash;             /* total play between motor (encoder) and joint, joint units */
    double edge_error_counts;    /* static encoder edge placement error, +-counts (< 0.5) */
    double encoder_noise_counts; /* read-time position noise (sigma, counts): edge chatter */
    double current_noise_a;      /* shunt ADC noise (sigma, A) */
    double current_lsb_a;        /* shunt ADC quantum (A); 0: not quantized */
    double stribeck_speed;       /* Stribeck velocity, joint units/s; 0: friction steps Fs -> Fc */
} plant_joint_params;

typedef struct {
    int32_t njoints;
    int32_t substeps;     /* integration steps per control period */
    double dt;            /* control period, s */
    double supply_v;      /* nominal bridge supply */
    double bridge_drop_v; /* L298 total saturation drop (both switches) */
    double gravity;
    double a2, a3, d5;      /* m: shoulder-elbow, elbow-wrist, wrist-gripper tip */
    double link_mass[3];    /* upper arm, forearm, wrist + gripper (kg) */
    double link_com[3];     /* COM distance from the link's proximal joint (m) */
    double link_inertia[3]; /* inertia about the COM, transverse axis (kg m^2) */
    double base_inertia;    /* turntable about the vertical axis (kg m^2) */
    double stuck_speed_cps; /* |speed| below this (counts/s) counts as "at rest" (Karnopp) */
    double tick_jitter_s;   /* control tick latency, uniform 0..this (s); 0: exact period */
    uint64_t seed;
    plant_joint_params joint[PJ];
} plant_params;

/* Faults and external inputs, writable by Python between runs. */
typedef struct {
    int32_t open_circuit;      /* motor lead open: no current, no torque */
    int32_t jammed;            /* joint locked where it is */
    int32_t encoder_stuck;     /* counter stops changing */
    int32_t encoder_reversed;  /* A/B swapped: counts go the other way */
    double glitch_rate_hz;     /* illegal-transition bursts per second */
    int32_t glitch_max_counts; /* each burst loses or gains 1..this many counts */
    int32_t pad_;
    double ext_torque;   /* N·m (N for the gripper) at the joint, constant */
    double ext_sine_amp; /* N·m amplitude ... */
    double ext_sine_hz;  /* ... and frequency */
    double ext_sine_t0;  /* s, phase origin */
} plant_joint_faults;

typedef struct {
    double supply_v;   /* actual supply (sag fault) */
    double payload_kg; /* mass held at the gripper tip */
    int32_t estop_input;
    int32_t pad_;
    plant_joint_faults joint[PJ];
} plant_inputs;

typedef struct {
    double t; /* s since plant start */
    uint64_t tick;
    double q[PJ], qd[PJ]; /* joint units, joint units / s */
    double current_a[PJ]; /* signed, averaged over the last period */
    double counts[PJ];    /* true position, config counts */
    int32_t encoder[PJ];  /* board counter (0 at boot) */
    uint16_t illegal[PJ]; /* illegal transitions pending for the next tick */
    uint8_t limit_switch[PJ];
    uint8_t mode[PJ]; /* bridge mode applied */
    double duty[PJ];
    int64_t raw_last[PJ]; /* counter reading at the last sensor read */
    uint64_t rng;
    double qm[PJ], qmd[PJ]; /* motor side (encoder) position / speed in joint units: = q, qd without backlash */
    uint64_t noise_rng;     /* sensor noise and tick jitter (separate from the fault stream) */
    double tick_delay_s;    /* latency of the current control tick after its nominal instant */
} plant_state;

/* Per-joint constants of the integration step, derived once from the parameters (which do
 * not change after plant_init): the same expressions the step used to evaluate every substep. */
typedef struct {
    double rotor_inertia; /* reflected to the joint: gear_ratio^2 * rotor inertia */
    double diag_inertia;  /* joint inertia + the reflected rotor: the mass matrix diagonal off the arm */
    double stuck_speed;   /* stuck_speed_cps in joint units/s */
    double coulomb;       /* motor-side Coulomb friction at the joint: gear_ratio * coulomb_nm */
    double stiction;      /* gear_ratio * stiction_nm */
    double viscous;       /* viscous_nm_s * gear_ratio */
} plant_joint_const;

/* The arm's mass matrix in the form the step uses: a diagonal for every joint, and the
 * planar arm's 3x3 block (shoulder, elbow, wrist pitch: the coupled joints, in joint-index
 * order); every off-diagonal entry outside the block is zero. */
typedef struct {
    double diag[PJ];    /* M[j][j] */
    double block[3][3]; /* M restricted to the coupled joints (plant.block_idx) */
    double bias[PJ];    /* velocity + gravity forces h */
    double grav[PJ];    /* the gravity part of h */
} plant_arm_terms;

typedef struct {
    plant_params p;
    plant_inputs in;
    plant_state s;
    /* Derived arm constants (recomputed when the payload changes). */
    double K[3][3]; /* planar kinetic coefficients in absolute angles */
    double Gc[3];   /* gravity moment coefficients (kg m) */
    double m_eff[3], c_eff[3], i_eff[3];
    double payload_cached;
    int arm_idx[5];         /* joint index per role, -1 if absent */
    edarm_actuators manual; /* used when no SIL is attached */
    FILE *log;
    float probe[PJ][12];
    edarm_sensors sensed; /* the last sensor reading handed to the board (tests, log) */
    /* derived at plant_init (not part of the Python binding) */
    plant_joint_const jc[PJ];
    int nblock;        /* coupled joints present (0 without a shoulder) */
    int block_idx[3];  /* their joint indices, ascending */
    int block_pos[PJ]; /* joint -> position in the block, -1 if lone */
    int role_pos[3];   /* shoulder, elbow, wrist pitch -> position in the block, -1 if absent */
} plant;

typedef void (*sil_tick_fn)(void *, const edarm_sensors *, edarm_actuators *);
typedef size_t (*sil_receive_fn)(void *, const uint8_t *, size_t);
typedef size_t (*sil_transmit_fn)(void *, uint8_t *, size_t);
typedef int (*sil_probe_fn)(const void *, int, float *, int);

typedef struct {
    void *sil; /* NULL: no board (bootloader / plant alone) */
    sil_tick_fn tick;
    sil_receive_fn receive;
    sil_transmit_fn transmit;
    sil_probe_fn probe; /* optional, for the log */
} plant_board;

typedef struct {
    const uint8_t *rx_buf; /* host -> board bytes waiting on the host side */
    uint64_t rx_len, rx_pos;
    uint8_t *tx_buf; /* board -> host bytes (the host's input buffer) */
    uint64_t tx_cap, tx_len;
    double rx_per_tick, tx_per_tick; /* USB byte budget per control period */
    double rx_credit, tx_credit;
    int32_t host_connected;
    int32_t stop_byte;     /* stop after a tick that delivered this byte (-1: never) */
    uint64_t stop_len;     /* stop once tx_len >= stop_len (0: never) */
    uint64_t tx_discarded; /* bytes written while no host had the port open */
} plant_link;

/* ------------------------------------------------------------------ helpers */

static inline uint64_t rng_next(uint64_t *s) {
    /* splitmix64: small, fast, and the same sequence on every platform */
    uint64_t z = (*s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

static inline double rng_uniform(uint64_t *s) { return (double)(rng_next(s) >> 11) * (1.0 / 9007199254740992.0); }

static inline double sgn(double x) { return (x > 0.0) - (x < 0.0); }

/* Standard normal deviate (Box-Muller; one of the pair is dropped: simple and deterministic). */
static inline double rng_gauss(uint64_t *s) {
    double u1 = rng_uniform(s), u2 = rng_uniform(s);
    if (u1 < 1e-300) u1 = 1e-300;
    return sqrt(-2.0 * log(u1)) * cos(2.0 * PLANT_PI * u2);
}

static inline double to_counts(const plant_joint_params *jp, double q) {
    return (q - jp->unit_at_count0) * jp->counts_per_unit;
}
static inline double from_counts(const plant_joint_params *jp, double c) {
    return jp->unit_at_count0 + c / jp->counts_per_unit;
}

/* ------------------------------------------------------------------ between the files */

/* plant_model.c */
void plant_read_sensors(plant *pl, edarm_sensors *out, int host_connected);
void plant_apply_actuators(plant *pl, const edarm_actuators *act);
void plant_step_period(plant *pl); /* one control period of the physics */

/* plant_link.c: one control period of USB pacing around the board's tick */
void plant_link_receive(const plant_board *board, plant_link *link);
int plant_link_transmit(const plant_board *board, plant_link *link); /* 1: a stop condition was met */

/* plant_runner.c */
int64_t plant_run(plant *pl, const plant_board *board, plant_link *link, int64_t max_ticks);

#endif
