#include <math.h>

#include "_servos.h"
/* Bioloid3D._servo_torques then mj_step, `steps` times: numpy's
   take((goal_index - q * gain).astype(intp), mode="clip") element by element. */
void sim3d_servo_steps(const sim3d_servos *s, int steps) {
    for (int k = 0; k < steps; k++) {
        for (int i = 0; i < s->n; i++) {
            double x = s->goal_index[i] - s->q[i] * s->gain[i];
            long long j = (long long)x;
            if (j < 0) j = 0;
            else if (j >= s->table_size) j = s->table_size - 1;
            s->torque[i] = s->table[j];
        }
        s->step(s->m, s->d);
    }
}


/* _tilt_cdeg */
static long long tilt_cdeg(double sin_tilt, double cdeg_per_rad) {
    double x = asin(sin_tilt < -1.0 ? -1.0 : (sin_tilt > 1.0 ? 1.0 : sin_tilt)) * cdeg_per_rad;
    return x >= 0 ? (long long)(x + 0.5) : -(long long)(-x + 0.5);
}

/* Bioloid3D._read_registers with a force quantum of 1 mN: the forces, and the tilts if gravity
   is vertical (else Python takes them from gravity's direction). */
void sim3d_read_boards(sim3d_boards *b) {
    const double *sd = b->sd;
    for (int i = 0; i < 8; i++) {
        double f;
        if (b->ideal) {
            f = sd[i] * 1000.0;
        } else {
            f = sd[i] * b->gain_mN_per_N[i] + b->offset_mN[i];
            if (b->noisy) f += b->noise[i] * b->gain[i];
        }
        b->mN[i] = f <= 0 ? 0 : (f >= b->saturated_mN ? (long long)b->saturated_mN : (long long)(f + 0.5));
    }
    if (!b->vertical) return;
    b->pitch[0] = tilt_cdeg(sd[10], b->cdeg_per_rad);
    b->pitch[1] = tilt_cdeg(sd[16], b->cdeg_per_rad);
    b->roll[0] = tilt_cdeg(sd[13], b->cdeg_per_rad);
    b->roll[1] = tilt_cdeg(sd[19], b->cdeg_per_rad);
}
