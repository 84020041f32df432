/* The lockstep runner: sensors -> USB receive -> SIL tick -> actuators -> plant -> USB
 * transmit, once per control period; the CSV log; open-loop experiments. */
#include "plant.h"

/* ------------------------------------------------------------------ log */

int plant_log_open(plant *pl, const char *path, const char *header) {
    if (pl->log) fclose(pl->log);
    pl->log = fopen(path, "w");
    if (!pl->log) return -1;
    fputs(header, pl->log);
    return 0;
}

int plant_log_close(plant *pl) {
    int rc = 0;
    if (pl->log) rc = fclose(pl->log);
    pl->log = NULL;
    return rc;
}

static void log_row(plant *pl, int have_board) {
    int j;
    FILE *f = pl->log;
    fprintf(f, "%.3f", pl->s.t);
    for (j = 0; j < pl->p.njoints; ++j) {
        const float *pr = pl->probe[j];
        fprintf(f, ",%.3f,%d,%.2f,%d,%.4f,%d,%.4f,%d", pl->s.counts[j], pl->s.encoder[j],
                pl->s.qd[j] * pl->p.joint[j].counts_per_unit, pl->s.limit_switch[j], pl->s.current_a[j], pl->s.mode[j],
                pl->s.duty[j], (int)pl->in.joint[j].jammed);
        if (have_board) fprintf(f, ",%.2f,%.4f,%.1f,%.0f", pr[1], pr[2], pr[5], pr[6]);
        else fputs(",,,,", f);
    }
    fputc('\n', f);
}

/* ------------------------------------------------------------------ runner */

/* Run up to max_ticks control periods in lockstep: sensors -> receive -> SIL tick ->
 * actuators -> plant -> transmit. Returns the number of periods run; stops early after a
 * period that delivered link->stop_byte or filled tx to stop_len. */
static int64_t run_loop(plant *pl, const plant_board *board, plant_link *link, int64_t max_ticks);

/* The firmware's ESO states decay into float subnormals while a joint rests in the dead
 * band; x86 handles those ~100x slower than normal floats (the Due's soft float does not
 * care). Flush-to-zero + denormals-are-zero during the run changes only values below
 * 1.2e-38 and keeps the emulator fast; the caller's FP mode is restored afterwards. */
int plant_flush_subnormals = 1;

int64_t plant_run(plant *pl, const plant_board *board, plant_link *link, int64_t max_ticks) {
#ifdef PLANT_HAVE_MXCSR
    unsigned int saved = _mm_getcsr();
    int64_t n;
    if (plant_flush_subnormals) _mm_setcsr(saved | 0x8040u); /* FTZ | DAZ */
    n = run_loop(pl, board, link, max_ticks);
    _mm_setcsr(saved);
    return n;
#else
    return run_loop(pl, board, link, max_ticks);
#endif
}

static int64_t run_loop(plant *pl, const plant_board *board, plant_link *link, int64_t max_ticks) {
    edarm_sensors sens;
    edarm_actuators act;
    int64_t n;
    int have_board = board && board->sil && board->tick;
    for (n = 0; n < max_ticks; ++n) {
        int stop = 0;
        plant_read_sensors(pl, &sens, link ? link->host_connected : 0);
        if (have_board) {
            if (link && board->receive) plant_link_receive(board, link);
            memset(&act, 0, sizeof(act));
            board->tick(board->sil, &sens, &act);
            plant_apply_actuators(pl, &act);
        } else {
            /* no board (plant alone, or the boot loader): the manual command, which the
             * emulator leaves at coast */
            plant_apply_actuators(pl, &pl->manual);
        }
        plant_step_period(pl);
        if (have_board && board->probe && pl->log) {
            int j;
            for (j = 0; j < pl->p.njoints; ++j) board->probe(board->sil, j, pl->probe[j], 12);
        }
        if (have_board && link && board->transmit) stop = plant_link_transmit(board, link);
        if (pl->log) log_row(pl, have_board && board->probe);
        if (stop) return n + 1;
    }
    return n;
}

/* ------------------------------------------------------------------ open-loop experiments */

/* Bang-bang on joint j with the board absent (the other joints keep their manual command):
 * drive `duty` for switch_ticks periods, then -duty until the joint's speed in the count
 * direction `dir` (+1/-1) is no longer positive, or limit_ticks in all. Returns the periods
 * run; *travel = counts moved in direction dir. */
int64_t plant_bang_bang(plant *pl, int j, double duty, int dir, int64_t switch_ticks, int64_t limit_ticks,
                        double *travel) {
    int64_t n;
    double x0;
    if (j < 0 || j >= pl->p.njoints) return -1;
    x0 = pl->s.counts[j];
    pl->manual.mode[j] = EDARM_BRIDGE_DRIVE;
    pl->manual.duty[j] = (float)duty;
    n = plant_run(pl, NULL, NULL, switch_ticks);
    pl->manual.duty[j] = (float)-duty;
    while (n < limit_ticks && dir * pl->s.qd[j] * pl->p.joint[j].counts_per_unit > 0.0)
        n += plant_run(pl, NULL, NULL, 1);
    if (travel) *travel = dir * (pl->s.counts[j] - x0);
    return n;
}
