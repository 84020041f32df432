/* ED-7220C plant dynamics (see plant.h for the file map; equations in docs/emulator.md). */
#include "plant.h"

/* Static placement error of encoder edge k (the k-1 -> k transition), in counts: a fixed
 * pattern per joint that repeats every motor revolution (slot and disk tolerances). */
static double edge_error(const plant *pl, int j, int64_t k);

/* Fold the payload into the wrist link as one rigid body (parallel-axis theorem). */
static void update_arm_constants(plant *pl) {
    const plant_params *p = &pl->p;
    double mp = pl->in.payload_kg > 0.0 ? pl->in.payload_kg : 0.0;
    int i;
    for (i = 0; i < 3; ++i) {
        pl->m_eff[i] = p->link_mass[i];
        pl->c_eff[i] = p->link_com[i];
        pl->i_eff[i] = p->link_inertia[i];
    }
    if (mp > 0.0) {
        double m4 = p->link_mass[2], c4 = p->link_com[2];
        double m = m4 + mp, c = (m4 * c4 + mp * p->d5) / m;
        pl->i_eff[2] = p->link_inertia[2] + m4 * (c4 - c) * (c4 - c) + mp * (p->d5 - c) * (p->d5 - c);
        pl->m_eff[2] = m;
        pl->c_eff[2] = c;
    }
    {
        double m2 = pl->m_eff[0], m3 = pl->m_eff[1], m4 = pl->m_eff[2];
        double c2 = pl->c_eff[0], c3 = pl->c_eff[1], c4 = pl->c_eff[2];
        double a2 = p->a2, a3 = p->a3;
        pl->K[0][0] = m2 * c2 * c2 + pl->i_eff[0] + (m3 + m4) * a2 * a2;
        pl->K[1][1] = m3 * c3 * c3 + pl->i_eff[1] + m4 * a3 * a3;
        pl->K[2][2] = m4 * c4 * c4 + pl->i_eff[2];
        pl->K[0][1] = pl->K[1][0] = (m3 * c3 + m4 * a3) * a2;
        pl->K[0][2] = pl->K[2][0] = m4 * a2 * c4;
        pl->K[1][2] = pl->K[2][1] = m4 * a3 * c4;
        pl->Gc[0] = m2 * c2 + (m3 + m4) * a2;
        pl->Gc[1] = m3 * c3 + m4 * a3;
        pl->Gc[2] = m4 * c4;
    }
    pl->payload_cached = pl->in.payload_kg;
}

/* Solve A x = b in place (n <= 3: the arm block), Gaussian elimination with partial pivoting. */
static int solve(int n, double A[3][3], double *b) {
    int i, j, k;
    for (k = 0; k < n; ++k) {
        int piv = k;
        double best = fabs(A[k][k]);
        for (i = k + 1; i < n; ++i)
            if (fabs(A[i][k]) > best) {
                best = fabs(A[i][k]);
                piv = i;
            }
        if (best < 1e-300) return -1;
        if (piv != k) {
            double t;
            for (j = 0; j < n; ++j) {
                t = A[k][j];
                A[k][j] = A[piv][j];
                A[piv][j] = t;
            }
            t = b[k];
            b[k] = b[piv];
            b[piv] = t;
        }
        for (i = k + 1; i < n; ++i) {
            double f;
            if (A[i][k] == 0.0) continue; /* the mass matrix is mostly block-diagonal */
            f = A[i][k] / A[k][k];
            for (j = k; j < n; ++j) A[i][j] -= f * A[k][j];
            b[i] -= f * b[k];
        }
    }
    for (i = n - 1; i >= 0; --i) {
        double s = b[i];
        for (j = i + 1; j < n; ++j) s -= A[i][j] * b[j];
        b[i] = s / A[i][i];
    }
    return 0;
}

/* Mass matrix M (joint space, including reflected rotor inertia; in block form, see
 * plant_arm_terms), velocity + gravity bias h, and the gravity part alone (the load the gear
 * friction scales with). */
static void arm_terms(plant *pl, plant_arm_terms *t) {
    const plant_params *p = &pl->p;
    int n = p->njoints, j;
    const int ib = pl->arm_idx[ROLE_BASE], is = pl->arm_idx[ROLE_SHOULDER];
    const int ie = pl->arm_idx[ROLE_ELBOW], iw = pl->arm_idx[ROLE_WRIST_PITCH];
    for (j = 0; j < n; ++j) {
        t->diag[j] = pl->jc[j].diag_inertia;
        t->bias[j] = 0.0;
        t->grav[j] = 0.0;
    }
    memset(t->block, 0, sizeof(t->block));
    if (is < 0) return;
    {
        /* Planar chain in absolute link angles phi (elevation above horizontal). */
        int idx[3] = {is, ie, iw};
        double phi[3], phid[3], c[3], s[3], H[3][3], cb[3], gb[3], dJ[3];
        double r[3];
        double q1d = ib >= 0 ? pl->s.qd[ib] : 0.0;
        double acc = 0.0, accd = 0.0;
        int a, b;
        for (a = 0; a < 3; ++a) {
            double qa = idx[a] >= 0 ? pl->s.q[idx[a]] : 0.0;
            double qad = idx[a] >= 0 ? pl->s.qd[idx[a]] : 0.0;
            acc += qa;
            accd += qad;
            phi[a] = acc;
            phid[a] = accd;
            c[a] = cos(phi[a]);
            s[a] = sin(phi[a]);
        }
        /* cos/sin of the angle differences from the three angles' own (3 sincos, not 9
         * more): cos(a-b) = ca cb + sa sb, sin(a-b) = sa cb - ca sb */
        for (a = 0; a < 3; ++a) {
            cb[a] = 0.0;
            for (b = 0; b < 3; ++b) {
                if (a == b) {
                    H[a][b] = pl->K[a][b];
                    continue;
                }
                H[a][b] = pl->K[a][b] * (c[a] * c[b] + s[a] * s[b]);
                cb[a] += pl->K[a][b] * (s[a] * c[b] - c[a] * s[b]) * phid[b] * phid[b];
            }
            gb[a] = p->gravity * pl->Gc[a] * c[a];
        }
        /* Base inertia J1 = Jb + sum m_i r_i^2 + sum I_i cos^2 phi_i, with r_i the COM
         * radius from the vertical axis; dJ1/dphi gives the centrifugal coupling. */
        {
            /* L[a][b]: the lever of link b in COM a's radius (the link length up to the COM's
             * own link, its COM distance there, nothing beyond) */
            const double lens[3] = {p->a2, p->a3, 0.0};
#define ARM_LEVER(a, b) ((b) == (a) ? pl->c_eff[a] : lens[b])
            for (a = 0; a < 3; ++a) {
                r[a] = 0.0;
                for (b = 0; b <= a; ++b) r[a] += ARM_LEVER(a, b) * c[b];
            }
            for (b = 0; b < 3; ++b) {
                dJ[b] = -2.0 * pl->i_eff[b] * c[b] * s[b];
                for (a = b; a < 3; ++a) dJ[b] += 2.0 * pl->m_eff[a] * r[a] * (-ARM_LEVER(a, b) * s[b]);
            }
#undef ARM_LEVER
            if (ib >= 0) {
                double J1 = p->base_inertia, J1d = 0.0;
                for (a = 0; a < 3; ++a) {
                    J1 += pl->m_eff[a] * r[a] * r[a] + pl->i_eff[a] * c[a] * c[a];
                    J1d += dJ[a] * phid[a];
                }
                t->diag[ib] += J1;
                t->bias[ib] += J1d * q1d;
            }
            for (a = 0; a < 3; ++a) cb[a] -= 0.5 * dJ[a] * q1d * q1d;
        }
        /* Relative joints: phi = S q with S lower-triangular ones, so M_q = S^T H S and
         * the generalized forces add up from the distal end (row j sums rows >= j). */
        {
            /* suffix sums: Hs[x][b] = sum_{y>=b} H[x][y], Ms[a][b] = sum_{x>=a} Hs[x][b] */
            double Hs[3][3], Ms[3][3];
            for (a = 0; a < 3; ++a) {
                Hs[a][2] = H[a][2];
                Hs[a][1] = H[a][1] + Hs[a][2];
                Hs[a][0] = H[a][0] + Hs[a][1];
            }
            for (b = 0; b < 3; ++b) {
                Ms[2][b] = Hs[2][b];
                Ms[1][b] = Hs[1][b] + Ms[2][b];
                Ms[0][b] = Hs[0][b] + Ms[1][b];
            }
            for (a = 0; a < 3; ++a) {
                double hs = 0.0, gs = 0.0;
                if (idx[a] < 0) continue;
                for (b = a; b < 3; ++b) {
                    hs += cb[b] + gb[b];
                    gs += gb[b];
                }
                t->bias[idx[a]] += hs;
                t->grav[idx[a]] += gs;
                for (b = 0; b < 3; ++b) {
                    if (idx[b] < 0) continue;
                    if (a == b) t->diag[idx[a]] += Ms[a][a];
                    else t->block[pl->role_pos[a]][pl->role_pos[b]] += Ms[a][b];
                }
            }
            for (a = 0; a < pl->nblock; ++a) t->block[a][a] = t->diag[pl->block_idx[a]];
        }
    }
}

/* ------------------------------------------------------------------ public API */

int plant_abi(void) { return PLANT_ABI; }
size_t plant_sizeof(int which) {
    switch (which) {
    case 0: return sizeof(plant_params);
    case 1: return sizeof(plant_inputs);
    case 2: return sizeof(plant_state);
    case 3: return sizeof(plant_link);
    case 4: return sizeof(plant_board);
    case 5: return sizeof(plant);
    case 6: return sizeof(edarm_sensors);
    case 7: return sizeof(edarm_actuators);
    default: return 0;
    }
}

static double edge_error(const plant *pl, int j, int64_t k) {
    const plant_joint_params *jp = &pl->p.joint[j];
    int64_t cpr = (int64_t)jp->counts_per_rev;
    uint64_t h;
    if (cpr < 1) cpr = 1;
    k %= cpr;
    if (k < 0) k += cpr;
    h = pl->p.seed ^ (0xA24BAED4963EE407ull * (uint64_t)(j + 1)) ^ ((uint64_t)k << 20);
    return jp->edge_error_counts * (2.0 * rng_uniform(&h) - 1.0);
}

/* The counter value an ideal decoder would hold at motor position c (config counts):
 * floor(c), with each edge moved by its placement error. */
static int64_t encoder_raw(const plant *pl, int j, double c) {
    int64_t k = (int64_t)floor(c);
    if (pl->p.joint[j].edge_error_counts <= 0.0) return k;
    if (c < (double)k + edge_error(pl, j, k)) return k - 1;
    if (c >= (double)(k + 1) + edge_error(pl, j, k + 1)) return k + 1;
    return k;
}

static double motor_counts(const plant *pl, int j) { return to_counts(&pl->p.joint[j], pl->s.qm[j]); }

/* Board (re)boot: the Due's counters start at 0 wherever the arm is. */
void plant_board_reset(plant *pl) {
    int j;
    for (j = 0; j < pl->p.njoints; ++j) {
        pl->s.encoder[j] = 0;
        pl->s.illegal[j] = 0;
        pl->s.raw_last[j] = encoder_raw(pl, j, motor_counts(pl, j));
    }
}

/* The step's per-joint constants and the arm block's layout (after arm_idx is known). */
static void derive_constants(plant *pl) {
    const plant_params *p = &pl->p;
    const int is = pl->arm_idx[ROLE_SHOULDER];
    int j;
    pl->nblock = 0;
    for (j = 0; j < PJ; ++j) pl->block_pos[j] = -1;
    for (j = 0; j < p->njoints; ++j) {
        const plant_joint_params *jp = &p->joint[j];
        plant_joint_const *c = &pl->jc[j];
        c->rotor_inertia = jp->gear_ratio * jp->gear_ratio * jp->rotor_inertia;
        c->diag_inertia = jp->joint_inertia + c->rotor_inertia;
        c->stuck_speed = p->stuck_speed_cps / fabs(jp->counts_per_unit);
        c->coulomb = jp->gear_ratio * jp->coulomb_nm;
        c->stiction = jp->gear_ratio * jp->stiction_nm;
        c->viscous = jp->viscous_nm_s * jp->gear_ratio;
        if (is >= 0 && (j == is || j == pl->arm_idx[ROLE_ELBOW] || j == pl->arm_idx[ROLE_WRIST_PITCH])) {
            pl->block_idx[pl->nblock] = j;
            pl->block_pos[j] = pl->nblock++;
        }
    }
    for (j = 0; j < 3; ++j) {
        const int idx = pl->arm_idx[ROLE_SHOULDER + j];
        pl->role_pos[j] = idx >= 0 ? pl->block_pos[idx] : -1;
    }
}

void plant_init(plant *pl, const plant_params *params) {
    int j;
    memset(pl, 0, sizeof(*pl));
    pl->p = *params;
    if (pl->p.substeps < 1) pl->p.substeps = 1;
    pl->in.supply_v = pl->p.supply_v;
    for (j = 0; j < 5; ++j) pl->arm_idx[j] = -1;
    for (j = 0; j < pl->p.njoints; ++j) {
        const plant_joint_params *jp = &pl->p.joint[j];
        if (jp->role > 0 && jp->role < 5) pl->arm_idx[jp->role] = j;
        pl->s.q[j] = from_counts(jp, jp->start_counts);
        /* the arm came to rest pushed down by gravity (or anywhere in the play): motor centred */
        pl->s.qm[j] = pl->s.q[j];
        pl->s.counts[j] = jp->start_counts;
        pl->manual.mode[j] = EDARM_BRIDGE_COAST;
    }
    derive_constants(pl);
    pl->s.rng = pl->p.seed ^ 0x5DEECE66Dull;
    pl->s.noise_rng = pl->p.seed ^ 0x2545F4914F6CDD1Dull;
    update_arm_constants(pl);
    plant_board_reset(pl);
}

/* Effective input gain seen at the motor encoder at the current pose, at rest:
 * counts/s^2 per unit of drive (the b0 the ESO assumes). */
double plant_input_gain(plant *pl, int j) {
    plant_arm_terms t;
    const plant_joint_params *jp = &pl->p.joint[j];
    double saved[PJ];
    int k;
    if (j < 0 || j >= pl->p.njoints) return 0.0;
    if (pl->payload_cached != pl->in.payload_kg) update_arm_constants(pl);
    for (k = 0; k < pl->p.njoints; ++k) {
        saved[k] = pl->s.qd[k];
        pl->s.qd[k] = 0.0;
    }
    arm_terms(pl, &t);
    for (k = 0; k < pl->p.njoints; ++k) pl->s.qd[k] = saved[k];
    return fabs(jp->gear_ratio * jp->kt_nm_per_a * (pl->in.supply_v - pl->p.bridge_drop_v) / jp->resistance_ohm /
                t.diag[j] * jp->counts_per_unit);
}

/* Gravity load at the joint (N·m) at the current pose, for docs and tests. */
double plant_gravity_torque(plant *pl, int j) {
    plant_arm_terms t;
    if (j < 0 || j >= pl->p.njoints) return 0.0;
    if (pl->payload_cached != pl->in.payload_kg) update_arm_constants(pl);
    arm_terms(pl, &t);
    return t.grav[j];
}

void plant_set_position(plant *pl, int j, double counts) {
    if (j < 0 || j >= pl->p.njoints) return;
    pl->s.q[j] = from_counts(&pl->p.joint[j], counts);
    pl->s.qd[j] = 0.0;
    pl->s.qm[j] = pl->s.q[j];
    pl->s.qmd[j] = 0.0;
    pl->s.counts[j] = counts;
}

/* Sensors as the Due sees them at the start of a period. */
void plant_read_sensors(plant *pl, edarm_sensors *out, int host_connected) {
    int j;
    double glitch_p;
    memset(out, 0, sizeof(*out));
    for (j = 0; j < pl->p.njoints; ++j) {
        const plant_joint_params *jp = &pl->p.joint[j];
        const plant_joint_faults *f = &pl->in.joint[j];
        double cnt = pl->s.counts[j];    /* joint side: the limit switch */
        double mc = motor_counts(pl, j); /* motor side: the encoder */
        int64_t raw, delta;
        if (jp->encoder_noise_counts > 0.0) mc += jp->encoder_noise_counts * rng_gauss(&pl->s.noise_rng);
        raw = encoder_raw(pl, j, mc);
        delta = raw - pl->s.raw_last[j];
        pl->s.raw_last[j] = raw;
        if (f->encoder_stuck) delta = 0;
        if (f->encoder_reversed) delta = -delta;
        glitch_p = f->glitch_rate_hz * pl->p.dt;
        if (glitch_p > 0.0 && rng_uniform(&pl->s.rng) < glitch_p) {
            int32_t mx = f->glitch_max_counts > 0 ? f->glitch_max_counts : 1;
            int32_t k = 1 + (int32_t)(rng_next(&pl->s.rng) % (uint64_t)mx);
            delta += (rng_next(&pl->s.rng) & 1u) ? k : -k;
            if (pl->s.illegal[j] < 0xFFFFu) pl->s.illegal[j]++;
        }
        pl->s.encoder[j] += (int32_t)delta;
        out->encoder_count[j] = pl->s.encoder[j];
        out->encoder_illegal[j] = pl->s.illegal[j];
        pl->s.illegal[j] = 0;
        {
            double ia = fabs(pl->s.current_a[j]);
            if (jp->current_noise_a > 0.0) ia += jp->current_noise_a * rng_gauss(&pl->s.noise_rng);
            if (ia < 0.0) ia = 0.0; /* the ADC reads no voltage below ground */
            if (jp->current_lsb_a > 0.0) ia = floor(ia / jp->current_lsb_a) * jp->current_lsb_a;
            out->current_a[j] = (float)ia;
        }
        if (jp->switch_dir != 0) {
            double edge = jp->switch_counts, hy = jp->switch_hysteresis_counts;
            double d = (jp->switch_dir < 0) ? (edge - cnt) : (cnt - edge);
            if (pl->s.limit_switch[j]) {
                if (d < -hy) pl->s.limit_switch[j] = 0;
            } else if (d >= 0.0) {
                pl->s.limit_switch[j] = 1;
            }
        }
        out->limit_switch[j] = pl->s.limit_switch[j];
    }
    out->estop_input = (uint8_t)(pl->in.estop_input != 0);
    out->host_connected = (uint8_t)(host_connected != 0);
    pl->sensed = *out;
}

void plant_apply_actuators(plant *pl, const edarm_actuators *act) {
    int j;
    for (j = 0; j < pl->p.njoints; ++j) {
        double d = act->duty[j];
        if (!(d == d)) d = 0.0; /* NaN from a broken controller: the PWM unit saturates */
        if (d > 1.0) d = 1.0;
        if (d < -1.0) d = -1.0;
        pl->s.mode[j] = act->mode[j];
        pl->s.duty[j] = (act->mode[j] == EDARM_BRIDGE_DRIVE) ? d : 0.0;
    }
}

/* Accelerations of the engaged/free joints for one friction guess: stuck joints get zero
 * acceleration; any whose holding force exceeds stiction is released, in the direction the
 * net force pushes. The mass matrix is block diagonal (plant_arm_terms): a lone joint is
 * solved by one division and decides its release alone (its holding force does not depend
 * on anyone's acceleration), so it needs no new solve; only the coupled arm block goes
 * through elimination, again only when one of its joints was released. The arithmetic and
 * its order are those of eliminating the whole system with the zero entries skipped. */
static void solve_accelerations(const plant *pl, const plant_arm_terms *t, const double *F, const double *Fc,
                                const double *Fs, int *stuck, int *dir, const int *engaged, double *acc) {
    const int n = pl->p.njoints, nb = pl->nblock;
    double alone[PJ];
    int alone_valid[PJ], j, it, a, c, solved = 0;
    int lone_ok = 1;     /* every lone joint free from the start has a usable diagonal */
    int released_ok = 1; /* ... and every lone joint released here */
    for (j = 0; j < n; ++j) {
        int released = 0;
        alone_valid[j] = 0;
        if (pl->block_pos[j] >= 0) continue;
        if (stuck[j] == 1) {
            double net = F[j] - t->bias[j];
            if (fabs(net) > Fs[j]) {
                stuck[j] = 0;
                dir[j] = (int)sgn(net);
                released = 1;
            }
        }
        if (!stuck[j]) {
            double d = t->diag[j] - (engaged[j] ? 0.0 : pl->jc[j].rotor_inertia); /* the rotor is not attached */
            if (fabs(d) < 1e-300) {
                if (released) released_ok = 0;
                else lone_ok = 0;
            } else {
                alone[j] = (F[j] - t->bias[j] - Fc[j] * dir[j]) / d;
                alone_valid[j] = 1;
            }
        }
    }
    for (it = 0; it <= n; ++it) {
        double A[3][3], b[3];
        int free_pos[3], nf = 0, released = 0;
        for (a = 0; a < nb; ++a)
            if (!stuck[pl->block_idx[a]]) free_pos[nf++] = a;
        for (a = 0; a < nf; ++a) {
            j = pl->block_idx[free_pos[a]];
            b[a] = F[j] - t->bias[j] - Fc[j] * dir[j];
            for (c = 0; c < nf; ++c) A[a][c] = t->block[free_pos[a]][free_pos[c]];
            if (!engaged[j]) A[a][a] -= pl->jc[j].rotor_inertia;
        }
        for (a = 0; a < nb; ++a) acc[pl->block_idx[a]] = 0.0;
        /* a lone joint released above joins the check from the second solve on */
        solved = lone_ok && (it == 0 || released_ok) && (nf == 0 || solve(nf, A, b) == 0);
        if (solved)
            for (a = 0; a < nf; ++a) acc[pl->block_idx[free_pos[a]]] = b[a];
        for (a = 0; a < nb; ++a) {
            double net;
            j = pl->block_idx[a];
            if (stuck[j] != 1) continue;
            net = F[j] - t->bias[j];
            for (c = 0; c < nb; ++c) net -= t->block[a][c] * acc[pl->block_idx[c]];
            if (fabs(net) > Fs[j]) {
                stuck[j] = 0;
                dir[j] = (int)sgn(net);
                released = 1;
            }
        }
        if (!released) break;
    }
    for (j = 0; j < n; ++j)
        if (pl->block_pos[j] < 0) acc[j] = (solved && alone_valid[j]) ? alone[j] : 0.0;
}

/* One integration step of length h: quasi-static motor current, coupled rigid body,
 * Karnopp stick/slip friction with gear-load-dependent friction (optionally Stribeck),
 * gear backlash between motor and joint, hard stops.
 *
 * Backlash: the motor side (rotor, gears, encoder) and the joint side (link) are one body
 * while the gear teeth touch ("engaged"); inside the play they move apart: the motor with
 * its rotor inertia, torque and no-load friction, the joint with no gear friction at all
 * (the load friction needs the mesh force). Engagement ends when the joint side would need
 * a pulling contact force; a free joint re-engages with an inelastic impact. */
static void step(plant *pl, double h, double *isum) {
    const plant_params *p = &pl->p;
    const int n = p->njoints;
    int j, k, pass, any_side = 0;
    plant_arm_terms t;
    double F[PJ], Fc[PJ], Fs[PJ], acc[PJ], Tm[PJ], Fx[PJ], accm[PJ];
    int stuck[PJ], dir[PJ], engaged[PJ], side[PJ];
    double vbus = pl->in.supply_v - p->bridge_drop_v;
    if (vbus < 0.0) vbus = 0.0;
    if (pl->payload_cached != pl->in.payload_kg) update_arm_constants(pl);
    arm_terms(pl, &t);
    for (j = 0; j < n; ++j) {
        const plant_joint_params *jp = &p->joint[j];
        const plant_joint_faults *f = &pl->in.joint[j];
        double wm = jp->gear_ratio * pl->s.qmd[j] * jp->wiring_sign; /* motor rad/s */
        double i = 0.0;
        uint8_t mode = pl->s.mode[j];
        if (!f->open_circuit) {
            if (mode == EDARM_BRIDGE_DRIVE) i = (pl->s.duty[j] * vbus - jp->kt_nm_per_a * wm) / jp->resistance_ohm;
            else if (mode == EDARM_BRIDGE_BRAKE) i = -jp->kt_nm_per_a * wm / jp->resistance_ohm;
            /* COAST: bridge open, the back-EMF stays below the supply so no diode conducts */
        }
        isum[j] += i * h;
        Tm[j] = jp->gear_ratio * (jp->kt_nm_per_a * i * jp->wiring_sign - pl->jc[j].viscous * pl->s.qmd[j]);
        Fx[j] = f->ext_torque;
        if (f->ext_sine_amp != 0.0)
            Fx[j] += f->ext_sine_amp * sin(2.0 * PLANT_PI * f->ext_sine_hz * (pl->s.t - f->ext_sine_t0));
        engaged[j] = 1;
        side[j] = 0;
        if (jp->backlash > 0.0 && !f->jammed) {
            double gap = pl->s.qm[j] - pl->s.q[j], half = 0.5 * jp->backlash, tol = 1e-9 * jp->backlash;
            double rel = pl->s.qmd[j] - pl->s.qd[j];
            if (gap >= half - tol && rel >= 0.0) side[j] = 1;        /* motor ahead, pushing + */
            else if (gap <= -half + tol && rel <= 0.0) side[j] = -1; /* motor behind, pushing - */
            else engaged[j] = 0;
            any_side |= side[j] != 0;
        }
    }
    /* pass: solve with the engagement guess; disengage joints whose contact would pull */
    for (pass = 0; pass <= n; ++pass) {
        int separated = 0;
        for (j = 0; j < n; ++j) {
            const plant_joint_params *jp = &p->joint[j];
            const plant_joint_faults *f = &pl->in.joint[j];
            if (engaged[j]) {
                F[j] = Tm[j] + Fx[j];
                Fc[j] = pl->jc[j].coulomb + jp->load_coulomb * fabs(t.grav[j]);
                Fs[j] = pl->jc[j].stiction + jp->load_stiction * fabs(t.grav[j]);
                if (f->jammed) {
                    stuck[j] = 2;
                    dir[j] = 0;
                } else if (fabs(pl->s.qd[j]) < pl->jc[j].stuck_speed) {
                    stuck[j] = 1;
                    dir[j] = 0;
                } else {
                    stuck[j] = 0;
                    dir[j] = (int)sgn(pl->s.qd[j]);
                    if (jp->stribeck_speed > 0.0) {
                        double r = pl->s.qd[j] / jp->stribeck_speed;
                        Fc[j] += (Fs[j] - Fc[j]) * exp(-r * r);
                    }
                }
            } else {
                /* joint side inside the play: no motor torque, no gear friction */
                F[j] = Fx[j];
                Fc[j] = Fs[j] = 0.0;
                stuck[j] = 0;
                dir[j] = 0;
            }
        }
        solve_accelerations(pl, &t, F, Fc, Fs, stuck, dir, engaged, acc);
        if (!any_side) break; /* no tooth contact to test */
        /* contact force the joint side needs from the motor: M_joint acc + bias - external */
        for (j = 0; j < n; ++j) {
            double need;
            const int a = pl->block_pos[j];
            if (!side[j] || !engaged[j]) continue;
            need = t.bias[j] - Fx[j];
            if (a >= 0)
                for (k = 0; k < pl->nblock; ++k) need += t.block[a][k] * acc[pl->block_idx[k]];
            else need += t.diag[j] * acc[j];
            need -= pl->jc[j].rotor_inertia * acc[j];
            if (need * side[j] < 0.0) {
                engaged[j] = 0;
                separated = 1;
            }
        }
        if (!separated) break;
    }
    /* motor sides of disengaged joints: rotor alone, no-load friction (Karnopp) */
    for (j = 0; j < n; ++j) {
        const plant_joint_params *jp = &p->joint[j];
        const plant_joint_const *jc = &pl->jc[j];
        double fc, fs, v;
        accm[j] = acc[j];
        if (engaged[j]) continue;
        fc = jc->coulomb;
        fs = jc->stiction;
        v = pl->s.qmd[j];
        if (fabs(v) < jc->stuck_speed) {
            accm[j] = fabs(Tm[j]) > fs ? (Tm[j] - fc * sgn(Tm[j])) / jc->rotor_inertia : 0.0;
            if (fabs(Tm[j]) <= fs) pl->s.qmd[j] = 0.0;
        } else {
            if (jp->stribeck_speed > 0.0) {
                double r = v / jp->stribeck_speed;
                fc += (fs - fc) * exp(-r * r);
            }
            accm[j] = (Tm[j] - fc * sgn(v)) / jc->rotor_inertia;
        }
    }
    for (j = 0; j < n; ++j) {
        const plant_joint_params *jp = &p->joint[j];
        double v = pl->s.qd[j], c;
        if (stuck[j]) {
            v = 0.0;
        } else {
            double nv = v + acc[j] * h;
            /* Coulomb friction cannot reverse the motion: stop at zero, re-test stiction next step. */
            if (dir[j] > 0 ? (v > 0.0 && nv < 0.0) : (dir[j] < 0 && v < 0.0 && nv > 0.0)) nv = 0.0;
            v = nv;
        }
        pl->s.q[j] += v * h;
        c = to_counts(jp, pl->s.q[j]);
        /* Hard stops: inelastic, in config counts (counts_per_unit may be negative). */
        if (c < jp->stop_lo_counts) {
            c = jp->stop_lo_counts;
            pl->s.q[j] = from_counts(jp, c);
            if (v * jp->counts_per_unit < 0.0) v = 0.0;
        } else if (c > jp->stop_hi_counts) {
            c = jp->stop_hi_counts;
            pl->s.q[j] = from_counts(jp, c);
            if (v * jp->counts_per_unit > 0.0) v = 0.0;
        }
        pl->s.qd[j] = v;
        pl->s.counts[j] = c;
        if (jp->backlash <= 0.0) {
            pl->s.qm[j] = pl->s.q[j];
            pl->s.qmd[j] = v;
        } else if (engaged[j] && side[j]) {
            pl->s.qm[j] = pl->s.q[j] + 0.5 * jp->backlash * side[j];
            pl->s.qmd[j] = v;
        } else {
            double vm = pl->s.qmd[j], nvm = vm + accm[j] * h, gap, half = 0.5 * jp->backlash;
            /* Coulomb friction cannot reverse the motion (as for the joint): stop, re-test next step */
            if (vm != 0.0 && sgn(nvm) == -sgn(vm)) nvm = 0.0;
            if (engaged[j]) { nvm = v; } /* engaged without a side: jammed joint, motor follows */
            pl->s.qm[j] += nvm * h;
            pl->s.qmd[j] = nvm;
            gap = pl->s.qm[j] - pl->s.q[j];
            if (gap > half || gap < -half) {
                /* the teeth meet: inelastic impact, momentum shared over rotor and joint */
                double jm = pl->jc[j].rotor_inertia, mj = t.diag[j] - jm, vc;
                if (mj < 0.0) mj = 0.0;
                vc = (jm * pl->s.qmd[j] + mj * pl->s.qd[j]) / (jm + mj);
                pl->s.qm[j] = pl->s.q[j] + (gap > 0.0 ? half : -half);
                pl->s.qmd[j] = vc;
                pl->s.qd[j] = vc;
            }
        }
    }
    pl->s.t += h;
}

/* One control period: from this tick's instant to the next one's. With tick jitter each
 * tick comes a random latency (uniform 0..tick_jitter_s) after its nominal instant k*T, so
 * the plant runs T + d(k+1) - d(k) between two sensor reads while the firmware assumes T. */
void plant_step_period(plant *pl) {
    double isum[PJ];
    int j, k, ns = pl->p.substeps;
    double next_delay = 0.0, span, h;
    if (pl->p.tick_jitter_s > 0.0) next_delay = pl->p.tick_jitter_s * rng_uniform(&pl->s.noise_rng);
    span = pl->p.dt + next_delay - pl->s.tick_delay_s;
    h = span / ns;
    for (j = 0; j < PJ; ++j) isum[j] = 0.0;
    for (k = 0; k < ns; ++k) step(pl, h, isum);
    for (j = 0; j < pl->p.njoints; ++j) pl->s.current_a[j] = isum[j] / span;
    pl->s.tick++;
    pl->s.tick_delay_s = next_delay;
    pl->s.t = (double)pl->s.tick * pl->p.dt + next_delay; /* no drift from summing substeps */
}
