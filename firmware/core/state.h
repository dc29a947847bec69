/* Perception: support foot, ZMP under it, and the 82-state grid (9x9 + FALLEN), mirroring
 * protocol/bipedq_core/chain.py (support_foot, grid_state, perceive, seesaw_stage) bit for bit. */
#ifndef BQ_STATE_H
#define BQ_STATE_H

#include <stdbool.h>
#include <stdint.h>

#include "zmp.h"

#define BQ_FOOT_RIGHT 0u
#define BQ_FOOT_LEFT 1u
#define BQ_FOOT_COUNT 2u
#define BQ_FORCES_PER_FOOT 4u

/* What one cycle's sensors say. forces are right f1..f4 then left f1..f4. */
typedef struct {
    uint16_t force_mN[BQ_FOOT_COUNT * BQ_FORCES_PER_FOOT];
    int16_t pitch_cdeg[BQ_FOOT_COUNT]; /* sole pitch, + = toe up */
    int16_t roll_cdeg[BQ_FOOT_COUNT];  /* sole roll, + = +x side up */
    uint8_t board_status[BQ_FOOT_COUNT];
} bq_sensors_t;

typedef struct {
    uint8_t support_foot; /* BQ_FOOT_RIGHT or BQ_FOOT_LEFT */
    uint8_t state;        /* 0..80 grid cell, BQ_STATE_FALLEN_STATE */
    bool fallen;
    bq_zmp_t zmp;         /* (0, 0) when the support foot is unloaded */
} bq_perception_t;

/* The foot carrying more load; ties go to the right foot. */
uint8_t bq_support_foot(const uint16_t force_mN[8]);
/* ZMP -> grid cell (row * cols + col, row from the heel, col from -x); FALLEN off the sole. */
uint8_t bq_grid_state(int32_t x_dmm, int32_t y_dmm);
/* Support foot, ZMP and state; FALLEN when the support foot is unloaded, tilts past
 * BQ_STATE_FALL_TILT_CDEG, or its ZMP is off the sole. */
void bq_perceive(const bq_sensors_t *sensors, bq_perception_t *out);
/* KTL state from the support sole's pitch: 0 rising (toe up), 1 level, 2 falling. */
uint8_t bq_seesaw_stage(int16_t pitch_cdeg);

#endif /* BQ_STATE_H */
