/* Zero moment point under one foot, paper Eq. 2, in integer 0.1 mm (the Cortex-M3 has no FPU).
 * Mirrors protocol/bipedq_core/chain.py zmp_dmm bit for bit: C division truncates toward zero, as
 * chain.div_trunc. Sensors: f1, f2 at the toe, f3, f4 at the heel; f2, f4 on the +x side. */
#ifndef BQ_ZMP_H
#define BQ_ZMP_H

#include <stdbool.h>
#include <stdint.h>

#include "gen/bq_messages.h"

/* The foot frame's origin is the sole's centre; +x lateral (robot's left), +y forward. */
typedef struct {
    int16_t x_dmm;
    int16_t y_dmm;
} bq_zmp_t;

/* ZMP of one foot from its four forces. False (and *zmp untouched) when the foot carries less
 * than BQ_STATE_MIN_SUPPORT_LOAD_MN: an unloaded foot has no ZMP, and we never divide by it. */
BQ_CHECK bool bq_zmp_dmm(const uint16_t force_mN[4], bq_zmp_t *zmp);
/* The same for a sole of another size (W, L in 0.1 mm, each <= 2000). */
BQ_CHECK bool bq_zmp_dmm_sized(const uint16_t force_mN[4], int32_t width_dmm, int32_t length_dmm, bq_zmp_t *zmp);

/* True when any of the four sensors reads its full scale (BQ_BUS_FORCE_SATURATED_MN) or the
 * foot board flags saturation (status bit 0). A saturated foot still has a ZMP (the host
 * computes it the same way); the fault bit tells the user the load is out of range. */
bool bq_foot_saturated(const uint16_t force_mN[4], uint8_t board_status);

#endif /* BQ_ZMP_H */
