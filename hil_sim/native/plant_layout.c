/* Struct layout tables for the Python binding (hil_sim/sil_abi.py). */
#include "plant.h"

/* Layout of every struct the Python binding mirrors (hil_sim/sil_abi.py checks each field's
 * offset and size): struct `which` (plant_sizeof numbering), field `index`; which = -1 lists
 * the structs (name, 0, sizeof). Returns 0, or -1 past the end. */
typedef struct {
    const char *name;
    size_t offset, size;
} plant_field_info;

#define PF(T, f) {#f, offsetof(T, f), sizeof(((T *)0)->f)}
static const plant_field_info k_params_fields[] = {PF(plant_params, njoints),
                                                   PF(plant_params, substeps),
                                                   PF(plant_params, dt),
                                                   PF(plant_params, supply_v),
                                                   PF(plant_params, bridge_drop_v),
                                                   PF(plant_params, gravity),
                                                   PF(plant_params, a2),
                                                   PF(plant_params, a3),
                                                   PF(plant_params, d5),
                                                   PF(plant_params, link_mass),
                                                   PF(plant_params, link_com),
                                                   PF(plant_params, link_inertia),
                                                   PF(plant_params, base_inertia),
                                                   PF(plant_params, stuck_speed_cps),
                                                   PF(plant_params, tick_jitter_s),
                                                   PF(plant_params, seed),
                                                   PF(plant_params, joint),
                                                   {0, 0, 0}};
static const plant_field_info k_joint_params_fields[] = {PF(plant_joint_params, role),
                                                         PF(plant_joint_params, linear),
                                                         PF(plant_joint_params, counts_per_unit),
                                                         PF(plant_joint_params, unit_at_count0),
                                                         PF(plant_joint_params, wiring_sign),
                                                         PF(plant_joint_params, gear_ratio),
                                                         PF(plant_joint_params, resistance_ohm),
                                                         PF(plant_joint_params, kt_nm_per_a),
                                                         PF(plant_joint_params, rotor_inertia),
                                                         PF(plant_joint_params, coulomb_nm),
                                                         PF(plant_joint_params, stiction_nm),
                                                         PF(plant_joint_params, viscous_nm_s),
                                                         PF(plant_joint_params, load_coulomb),
                                                         PF(plant_joint_params, load_stiction),
                                                         PF(plant_joint_params, joint_inertia),
                                                         PF(plant_joint_params, stop_lo_counts),
                                                         PF(plant_joint_params, stop_hi_counts),
                                                         PF(plant_joint_params, switch_counts),
                                                         PF(plant_joint_params, switch_dir),
                                                         PF(plant_joint_params, switch_hysteresis_counts),
                                                         PF(plant_joint_params, start_counts),
                                                         PF(plant_joint_params, counts_per_rev),
                                                         PF(plant_joint_params, backlash),
                                                         PF(plant_joint_params, edge_error_counts),
                                                         PF(plant_joint_params, encoder_noise_counts),
                                                         PF(plant_joint_params, current_noise_a),
                                                         PF(plant_joint_params, current_lsb_a),
                                                         PF(plant_joint_params, stribeck_speed),
                                                         {0, 0, 0}};
static const plant_field_info k_inputs_fields[] = {PF(plant_inputs, supply_v),    PF(plant_inputs, payload_kg),
                                                   PF(plant_inputs, estop_input), PF(plant_inputs, pad_),
                                                   PF(plant_inputs, joint),       {0, 0, 0}};
static const plant_field_info k_joint_faults_fields[] = {
    PF(plant_joint_faults, open_circuit),   PF(plant_joint_faults, jammed),
    PF(plant_joint_faults, encoder_stuck),  PF(plant_joint_faults, encoder_reversed),
    PF(plant_joint_faults, glitch_rate_hz), PF(plant_joint_faults, glitch_max_counts),
    PF(plant_joint_faults, pad_),           PF(plant_joint_faults, ext_torque),
    PF(plant_joint_faults, ext_sine_amp),   PF(plant_joint_faults, ext_sine_hz),
    PF(plant_joint_faults, ext_sine_t0),    {0, 0, 0}};
static const plant_field_info k_state_fields[] = {
    PF(plant_state, t),         PF(plant_state, tick),         PF(plant_state, q),
    PF(plant_state, qd),        PF(plant_state, current_a),    PF(plant_state, counts),
    PF(plant_state, encoder),   PF(plant_state, illegal),      PF(plant_state, limit_switch),
    PF(plant_state, mode),      PF(plant_state, duty),         PF(plant_state, raw_last),
    PF(plant_state, rng),       PF(plant_state, qm),           PF(plant_state, qmd),
    PF(plant_state, noise_rng), PF(plant_state, tick_delay_s), {0, 0, 0}};
static const plant_field_info k_link_fields[] = {
    PF(plant_link, rx_buf),      PF(plant_link, rx_len),         PF(plant_link, rx_pos),
    PF(plant_link, tx_buf),      PF(plant_link, tx_cap),         PF(plant_link, tx_len),
    PF(plant_link, rx_per_tick), PF(plant_link, tx_per_tick),    PF(plant_link, rx_credit),
    PF(plant_link, tx_credit),   PF(plant_link, host_connected), PF(plant_link, stop_byte),
    PF(plant_link, stop_len),    PF(plant_link, tx_discarded),   {0, 0, 0}};
static const plant_field_info k_board_fields[] = {PF(plant_board, sil),     PF(plant_board, tick),
                                                  PF(plant_board, receive), PF(plant_board, transmit),
                                                  PF(plant_board, probe),   {0, 0, 0}};
static const plant_field_info k_plant_fields[] = {
    PF(plant, in), PF(plant, s), PF(plant, manual), PF(plant, sensed), {0, 0, 0}};
static const plant_field_info k_sensors_fields[] = {PF(edarm_sensors, encoder_count),
                                                    PF(edarm_sensors, encoder_illegal),
                                                    PF(edarm_sensors, current_a),
                                                    PF(edarm_sensors, limit_switch),
                                                    PF(edarm_sensors, estop_input),
                                                    PF(edarm_sensors, host_connected),
                                                    {0, 0, 0}};
static const plant_field_info k_actuators_fields[] = {PF(edarm_actuators, duty), PF(edarm_actuators, mode), {0, 0, 0}};
static const plant_field_info k_structs[] = {{"plant_params", 0, sizeof(plant_params)},
                                             {"plant_inputs", 0, sizeof(plant_inputs)},
                                             {"plant_state", 0, sizeof(plant_state)},
                                             {"plant_link", 0, sizeof(plant_link)},
                                             {"plant_board", 0, sizeof(plant_board)},
                                             {"plant", 0, sizeof(plant)},
                                             {"edarm_sensors", 0, sizeof(edarm_sensors)},
                                             {"edarm_actuators", 0, sizeof(edarm_actuators)},
                                             {"plant_joint_params", 0, sizeof(plant_joint_params)},
                                             {"plant_joint_faults", 0, sizeof(plant_joint_faults)},
                                             {0, 0, 0}};
#undef PF

int plant_layout(int which, int index, const char **name, size_t *offset, size_t *size) {
    static const plant_field_info *const tables[] = {
        k_params_fields, k_inputs_fields,  k_state_fields,     k_link_fields,         k_board_fields,
        k_plant_fields,  k_sensors_fields, k_actuators_fields, k_joint_params_fields, k_joint_faults_fields};
    const plant_field_info *t;
    int i;
    if (which == -1) t = k_structs;
    else if (which >= 0 && which < (int)(sizeof(tables) / sizeof(tables[0]))) t = tables[which];
    else return -1;
    for (i = 0; t[i].name; ++i)
        if (i == index) {
            if (name) *name = t[i].name;
            if (offset) *offset = t[i].offset;
            if (size) *size = t[i].size;
            return 0;
        }
    return -1;
}
