#include "policy.h"

#include <stdint.h>

/* The AX-12 position scale, from the profile's [servos] (signed: it scales signed offsets). */
#define SERVO_COUNTS ((int32_t)BQ_SERVOS_POSITION_COUNTS)
#define SERVO_RANGE_CDEG ((int32_t)BQ_SERVOS_POSITION_RANGE_CDEG)

int32_t bq_div_round(int64_t n, int32_t d)
{
    const int64_t magnitude = n < 0 ? -n : n;
    const int32_t q = (int32_t)((2 * magnitude + d) / (2 * (int64_t)d));
    return n < 0 ? -q : q;
}

static uint32_t experience_base(const bq_table_view_t *t, uint8_t experience)
{
    return t->base + BQ_TABLE_HEADER_BYTES + (uint32_t)experience * BQ_TABLE_EXPERIENCE_BYTES;
}

static bool indices_ok(const bq_table_view_t *t, uint8_t experience, uint8_t phase)
{
    return t->generation != 0u && experience < t->experiences && phase >= 1u && phase <= BQ_TABLE_PHASES;
}

bq_err_t bq_policy_greedy_action(const bq_table_view_t *t, uint8_t experience, uint8_t phase,
                                 uint8_t state, uint8_t *action)
{
    if (!indices_ok(t, experience, phase) || state >= BQ_STATE_STATE_COUNT) {
        return BQ_ERR_BAD_OFFSET;
    }
    uint8_t row[BQ_TABLE_ACTIONS * 2u];
    const uint32_t off = experience_base(t, experience) +
                         ((uint32_t)(phase - 1u) * BQ_STATE_STATE_COUNT + state) * BQ_TABLE_ACTIONS * 2u;
    if (t->flash->read(t->flash->ctx, off, row, sizeof row) != 0) {
        return BQ_ERR_FLASH;
    }
    *action = bq_greedy_action_le(row);
    return BQ_ERR_OK;
}

uint8_t bq_greedy_action_le(const uint8_t q_row_le[BQ_TABLE_ACTIONS * 2u])
{
    uint8_t best = 0;
    int16_t best_q = (int16_t)bq_le16(q_row_le);
    for (uint8_t a = 1; a < BQ_TABLE_ACTIONS; a++) {
        const int16_t q = (int16_t)bq_le16(q_row_le + 2u * a);
        if (q > best_q) { /* strictly greater: ties stay with the lowest index */
            best = a;
            best_q = q;
        }
    }
    return best;
}

bq_err_t bq_policy_bias_mean(const bq_table_view_t *t, uint8_t experience, uint8_t phase,
                             uint8_t action, int16_t bias_mean_cdeg[BQ_TABLE_ELEMENTS])
{
    if (!indices_ok(t, experience, phase) || action >= BQ_TABLE_ACTIONS) {
        return BQ_ERR_BAD_OFFSET;
    }
    uint8_t raw[BQ_TABLE_ELEMENTS * 2u];
    const uint32_t off = experience_base(t, experience) + BQ_TABLE_Q_BYTES +
                         ((uint32_t)(phase - 1u) * BQ_TABLE_ACTIONS + action) * BQ_TABLE_ELEMENTS * 2u;
    if (t->flash->read(t->flash->ctx, off, raw, sizeof raw) != 0) {
        return BQ_ERR_FLASH;
    }
    for (uint32_t i = 0; i < BQ_TABLE_ELEMENTS; i++) {
        bias_mean_cdeg[i] = (int16_t)bq_le16(raw + 2u * i);
    }
    return BQ_ERR_OK;
}

bq_err_t bq_policy_experience(const bq_table_view_t *t, uint8_t stage, uint8_t *experience)
{
    if (t->ktl_stages == 0u) {
        *experience = 0;
        return BQ_ERR_OK;
    }
    if (t->generation == 0u || stage >= t->ktl_stages) {
        return BQ_ERR_BAD_OFFSET;
    }
    uint8_t raw[BQ_TABLE_MAX_EXPERIENCES * 2u];
    const uint32_t off = experience_base(t, t->experiences) + (uint32_t)stage * t->experiences * 2u;
    if (t->flash->read(t->flash->ctx, off, raw, 2u * t->experiences) != 0) {
        return BQ_ERR_FLASH;
    }
    uint8_t best = 0;
    for (uint8_t e = 1; e < t->experiences; e++) {
        if ((int16_t)bq_le16(raw + 2u * e) > (int16_t)bq_le16(raw + 2u * best)) {
            best = e;
        }
    }
    *experience = best;
    return BQ_ERR_OK;
}

void bq_element_angles(uint8_t action, const int16_t bias_mean_cdeg[BQ_TABLE_ELEMENTS],
                       int32_t theta_cdeg[BQ_TABLE_ELEMENTS])
{
    for (uint32_t i = 0; i < BQ_TABLE_ELEMENTS; i++) {
        theta_cdeg[i] = (int32_t)BQ_ACTIONS_DELTA_CDEG[action][i] + bias_mean_cdeg[i];
    }
}

/* cdeg -> AX-12 counts, rounded half away from zero. The 32-bit path (a hardware divide on the
 * Cortex-M3) covers every offset the profile's gains can produce; int64 only beyond it. */
static int32_t servo_counts(int32_t offset_cdeg)
{
    const int32_t limit = INT32_MAX / SERVO_COUNTS / 2 - SERVO_RANGE_CDEG;
    if (offset_cdeg > -limit && offset_cdeg < limit) {
        const int32_t n = offset_cdeg * SERVO_COUNTS;
        const int32_t q = (2 * (n < 0 ? -n : n) + SERVO_RANGE_CDEG) / (2 * SERVO_RANGE_CDEG);
        return n < 0 ? -q : q;
    }
    return bq_div_round((int64_t)offset_cdeg * SERVO_COUNTS, SERVO_RANGE_CDEG);
}

void bq_goal_positions(const uint16_t pose[BQ_ROBOT_SERVO_COUNT], const int32_t *theta_cdeg,
                       uint16_t goal_position[BQ_ROBOT_SERVO_COUNT])
{
    for (uint32_t j = 0; j < BQ_ROBOT_SERVO_COUNT; j++) {
        int32_t counts = pose[j];
        if (theta_cdeg != NULL) {
            int32_t offset_cdeg = 0; /* |gain| <= 127, |theta| < 2^16: fits int32 */
            for (uint32_t i = 0; i < BQ_TABLE_ELEMENTS; i++) {
                offset_cdeg += (int32_t)BQ_SERVOS_ELEMENT_GAIN[j][i] * theta_cdeg[i];
            }
            counts += servo_counts(offset_cdeg);
        }
        if (counts < (int32_t)BQ_SERVOS_MIN_COUNT[j]) {
            counts = BQ_SERVOS_MIN_COUNT[j];
        } else if (counts > (int32_t)BQ_SERVOS_MAX_COUNT[j]) {
            counts = BQ_SERVOS_MAX_COUNT[j];
        }
        goal_position[j] = (uint16_t)counts;
    }
}
