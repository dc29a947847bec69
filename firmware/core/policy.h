/* The greedy policy over a committed table read in place from flash (never copied whole),
 * and the mapping to servo goals. Mirrors chain.py greedy_action, element_angles_cdeg,
 * goal_positions bit for bit. */
#ifndef BQ_POLICY_H
#define BQ_POLICY_H

#include <stdint.h>

#include "gen/bq_messages.h"
#include "gen/bq_profile.h"
#include "hal.h"
#include "table_format.h"

/* No paradigm action in force (the profile's [actions] no_action). */
#define BQ_NO_ACTION BQ_ACTIONS_NO_ACTION

/* Where a committed table lies in flash, and its shape. */
typedef struct {
    const bq_flash_t *flash;
    uint32_t base;         /* flash offset of the table's first byte */
    uint32_t generation;   /* 0 = no table */
    uint8_t experiences;   /* E */
    uint8_t ktl_stages;    /* S (0 when the table has no KTL section) */
} bq_table_view_t;

/* Round half away from zero, d > 0 (chain.div_round). */
int32_t bq_div_round(int64_t n, int32_t d);

/* argmax over one Q row of 16 little-endian i16, ties to the lowest index. */
uint8_t bq_greedy_action_le(const uint8_t q_row_le[BQ_TABLE_ACTIONS * 2u]);
/* argmax_a Q[experience][phase-1][state][a], ties to the lowest index (one 32-byte read).
 * phase 1..7. BQ_ERR_FLASH when the read fails, BQ_ERR_BAD_OFFSET for indices out of range. */
BQ_CHECK bq_err_t bq_policy_greedy_action(const bq_table_view_t *t, uint8_t experience, uint8_t phase,
                                          uint8_t state, uint8_t *action);
/* Bm[experience][phase-1][action][0..6] in cdeg (one 14-byte read). */
BQ_CHECK bq_err_t bq_policy_bias_mean(const bq_table_view_t *t, uint8_t experience, uint8_t phase,
                                      uint8_t action, int16_t bias_mean_cdeg[BQ_TABLE_ELEMENTS]);
/* KTL (Eq. 10 greedy): argmax_e KTL_Q[stage][e]; experience 0 for a table without KTL. */
BQ_CHECK bq_err_t bq_policy_experience(const bq_table_view_t *t, uint8_t stage, uint8_t *experience);
/* Eq. 3 and Eq. 4 with B = Bm: theta_k = delta_theta_k + Bm[k] (cdeg). */
void bq_element_angles(uint8_t action, const int16_t bias_mean_cdeg[BQ_TABLE_ELEMENTS],
                       int32_t theta_cdeg[BQ_TABLE_ELEMENTS]);
/* pose[j] + round(sum_i gain[j][i] * theta_i * BQ_SERVOS_POSITION_COUNTS / BQ_SERVOS_POSITION_RANGE_CDEG),
 * clamped to the servo's limits.
 * theta NULL = the pose alone (clamped). */
void bq_goal_positions(const uint16_t pose[BQ_ROBOT_SERVO_COUNT], const int32_t *theta_cdeg,
                       uint16_t goal_position[BQ_ROBOT_SERVO_COUNT]);

#endif /* BQ_POLICY_H */
