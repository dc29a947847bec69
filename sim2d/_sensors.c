/* sim2d's per-control-period hot path in C: leg coupling, physics steps, state and contact
 * reads, foot-sensor registers. The same arithmetic, in the same order, as the pure Python
 * path of sim2d/model.py (BipedModel._period_python and friends), so both give bit-identical
 * runs; built with -ffp-contract=off and no fast-math for exactly that reason.
 * Chipmunk and pymunk.batch functions come in as pointers from pymunk's own cffi module:
 * nothing here links against pymunk. Batch records: arbiters [impulse(2) normal(2)
 * point_a_1(2) point_b_1(2) point_a_2(2) point_b_2(2)] with ints [body a, body b, contact count];
 * bodies [angle x y]. sim2d_walk_fixed walks a fixed policy phase after phase, perceiving with
 * the firmware's own C (firmware/core/state.c, zmp.c). */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>

#include "_sensors.h"
#include "state.h"             /* the firmware's perception (firmware/core), built in beside this */
#include "policy.h"            /* the firmware's goal positions, built in beside this too */
#include "gen/bq_profile.h"

static void read_plane(const sim2d_model *m, const sim2d_plane *p)
{
    p->body_floats->num = 0; p->body_ints->num = 0;
    m->each_body(p->space, m->body_iter, p->body_data);
    p->arb_floats->num = 0; p->arb_ints->num = 0;
    m->each_arbiter(p->space, m->arb_iter, p->arb_data);
}

static double leg_length(const sim2d_model *m, int side)
{
    const double *st = m->sag.body_floats->arr;
    const int32_t knee = m->leg_rows[side][0], ankle = m->leg_rows[side][1], torso = m->leg_rows[side][2];
    const double ta = st[knee];
    const double hx = st[knee + 1] - m->thigh_m * sin(ta);
    const double hy = st[knee + 2] + m->thigh_m * cos(ta);
    const double a = st[torso];
    return (hx - st[ankle + 1]) * -sin(a) + (hy - st[ankle + 2]) * cos(a);
}

static void sole_loads(const sim2d_plane *p, double inv_dt, double load[2], double plus[2])
{
    const double half = p->sole_half_m;
    const double inv_span = 1.0 / (2 * half);
    const double *st = p->body_floats->arr;
    const uintptr_t *ids = p->arb_ints->arr;
    const double *arb = p->arb_floats->arr;
    int have_frames = 0;
    double fx[2] = {0, 0}, fy[2] = {0, 0}, c[2] = {0, 0}, sn[2] = {0, 0};
    load[0] = load[1] = plus[0] = plus[1] = 0.0;
    for (int k = 0; k < p->arb_ints->num; k += p->arb_int_stride) {
        const uintptr_t a = ids[k], b = ids[k + 1];
        int side;
        if (a == p->foot_id[0] || b == p->foot_id[0]) side = 0;
        else if (a == p->foot_id[1] || b == p->foot_id[1]) side = 1;
        else continue;
        if (!have_frames) {
            for (int s = 0; s < 2; s++) {
                const double *r = st + p->foot_row[s];
                fx[s] = r[1]; fy[s] = r[2]; c[s] = cos(r[0]); sn[s] = sin(r[0]);
            }
            have_frames = 1;
        }
        const double *f = arb + (int64_t)(k / p->arb_int_stride) * p->arb_stride;
        const double n = fabs(f[0] * f[2] + f[1] * f[3]) * inv_dt;
        double u = (0.5 * (f[4] + f[6]) - fx[side]) * c[side] + (0.5 * (f[5] + f[7]) - fy[side]) * sn[side];
        if (ids[k + 2] == 2) {   /* two-point contact: its impulse shared equally */
            const double u2 = (0.5 * (f[8] + f[10]) - fx[side]) * c[side] + (0.5 * (f[9] + f[11]) - fy[side]) * sn[side];
            u = 0.5 * (u + u2);
        }
        double share = (u + half) * inv_span;
        share = share < 0.0 ? 0.0 : (share > 1.0 ? 1.0 : share);
        load[side] += n;
        plus[side] += n * share;
    }
}

static int32_t cdeg(double angle_rad, double cdeg_per_rad)
{
    const double x = angle_rad * cdeg_per_rad;
    return x >= 0 ? (int32_t)(x + 0.5) : -(int32_t)(-x + 0.5);
}

/* The foot boards' registers from the buffers of the last read. */
void sim2d_registers(sim2d_model *m)
{
    const double inv_dt = 1.0 / m->dt;
    double lat_load[2], lat_plus[2], sag_load[2], sag_toe[2];
    sole_loads(&m->lat, inv_dt, lat_load, lat_plus);
    sole_loads(&m->sag, inv_dt, sag_load, sag_toe);
    for (int side = 0; side < 2; side++) {
        /* the mean of the two planes' loads on the foot, as model.py: same operations, same order */
        const double n = 0.5 * (lat_load[side] + sag_load[side]) * 1000.0;
        const double px = lat_load[side] > 0 ? lat_plus[side] / lat_load[side] : 0.5;
        const double py = sag_load[side] > 0 ? sag_toe[side] / sag_load[side] : 0.5;
        const double toe = n * py, heel = n * (1.0 - py);
        const double corner[4] = {toe * (1.0 - px), toe * px, heel * (1.0 - px), heel * px};
        for (int k = 0; k < 4; k++) {
            const int i = 4 * side + k;
            const double noise = m->noise_scale_mN[i] * m->noise_z[i];   /* as numpy's normal() */
            const double f = (corner[k] + noise) * m->gain[i] + m->offset_mN[i];
            int64_t v;
            if (f <= 0) v = 0;
            else if (m->quantum_mN <= 1) v = f >= m->saturated_mN ? m->saturated_mN : (int64_t)(f + 0.5);
            else {
                v = (int64_t)(f / m->quantum_mN + 0.5) * m->quantum_mN;
                if (v > m->saturated_mN) v = m->saturated_mN;
            }
            m->forces_mN[4 * side + k] = (int32_t)v;
        }
    }
    for (int s = 0; s < 2; s++) {
        m->pitch[s] = cdeg(m->sag.body_floats->arr[m->sag.foot_row[s]] + m->pitch_offset_rad, m->cdeg_per_rad);
        m->roll[s] = cdeg(m->lat.body_floats->arr[m->lat.foot_row[s]], m->cdeg_per_rad);
    }
}

/* One control period: couple the lateral legs to the sagittal ones, step both planes,
 * read them, compute the registers. noise_z must hold this period's draws. */
void sim2d_period(sim2d_model *m)
{
    for (int side = 0; side < 2; side++) {
        const double length = leg_length(m, side);
        if (fabs(length - m->lateral_length[side]) > 1e-5) {  /* skip sub-0.01 mm changes */
            m->lateral_length[side] = length;
            const vec2 anchor = {0.0, -length};
            m->set_anchor_a(m->ankle_pivot[side], anchor);
        }
    }
    for (int i = 0; i < m->substeps; i++) {
        m->step(m->sag.space, m->dt);
        m->step(m->lat.space, m->dt);
    }
    read_plane(m, &m->sag);
    read_plane(m, &m->lat);
    sim2d_registers(m);
}

/* The registers show a fall: sim2d.model.fallen_by_registers, the same comparisons. */
static int fallen(const sim2d_model *m)
{
    const int32_t *f = m->forces_mN;
    const int64_t right = (int64_t)f[0] + f[1] + f[2] + f[3];
    const int64_t left = (int64_t)f[4] + f[5] + f[6] + f[7];
    const int foot = left > right ? 1 : 0;
    if ((foot ? left : right) < m->min_support_load_mN) return 1;
    return abs(m->pitch[foot]) > m->fall_tilt_cdeg || abs(m->roll[foot]) > m->fall_tilt_cdeg;
}

/* Up to `cycles` control periods on the same goals, period k's noise from row k of the
 * buffer noise_z points to (8 doubles a row); with stop_at_fall, stops after the first period
 * whose registers show a fall. Returns the periods run; noise_z points to row 0 again. */
int32_t sim2d_walk(sim2d_model *m, int32_t cycles, int32_t stop_at_fall)
{
    double *const rows = m->noise_z;
    int32_t k = 0;
    while (k < cycles) {
        m->noise_z = rows + 8 * (int64_t)k;
        sim2d_period(m);
        k++;
        if (stop_at_fall && fallen(m)) break;
    }
    m->noise_z = rows;
    return k;
}

/* The 18 goals (AX-12 counts, servo ID order), as BipedModel.set_goals' Python loop sets them:
 * each goal that differs from the last turns its joint in every plane that has the servo to
 * sim2d.robot.joint_angle_rad (sign * ((count + offset) - centre) * rad per count, in that
 * order). Returns -1, or the first changed goal outside 0..1023: the goals before it are set
 * then, and the last goals kept as they were, as the Python loop leaves them. */
int32_t sim2d_set_goals(sim2d_model *m, const int32_t *goals)
{
    for (int32_t i = 0; i < 18; i++) {
        const int32_t g = goals[i];
        if (g == m->goals[i]) continue;
        if (g < 0 || g > 1023) return i;
        for (int32_t k = 0; k < m->servo_planes[i]; k++) {
            const sim2d_servo *s = &m->servo[i][k];
            const double q = s->sign * (((double)g + s->offset_counts) - m->centre_count) * m->rad_per_count;
            if (s->band) {
                m->set_limit_min(s->joint, q - s->half_play_rad);
                m->set_limit_max(s->joint, q + s->half_play_rad);
            } else {
                m->set_gear_phase(s->joint, q);
            }
        }
    }
    for (int32_t i = 0; i < 18; i++) m->goals[i] = goals[i];
    return -1;
}

/* ---- a greedy walk (sim2d_fixed_walk in _sensors.h) ---- */

/* The firmware's perception (firmware/core/state.c) of the registers: what the robot computes
 * from the same forces and angles, pinned to bipedq_core.chain by the shared vectors. The
 * angles are int16 on the bus; clamping a larger one keeps its sign and its tilt past the limit. */
static int16_t int16_clamped(int32_t v) { return (int16_t)(v > 32767 ? 32767 : (v < -32767 ? -32767 : v)); }

static void perceive_registers(const sim2d_model *m, bq_perception_t *p, int32_t *stage)
{
    bq_sensors_t s = {{0}, {0}, {0}, {0}};
    for (int i = 0; i < 8; i++) s.force_mN[i] = (uint16_t)m->forces_mN[i];  /* 0..65535 (saturated_mN) */
    for (int i = 0; i < 2; i++) {
        s.pitch_cdeg[i] = int16_clamped(m->pitch[i]);
        s.roll_cdeg[i] = int16_clamped(m->roll[i]);
    }
    bq_perceive(&s, p);
    *stage = bq_seesaw_stage(s.pitch_cdeg[p->support_foot]);
}

/* A walk's slot of (variant, phase, state, stage): ((variant * 7 + phase - 1) * STATE_COUNT +
 * state) * 3 + stage, so slot / SLOTS_PER_PHASE is the (variant, phase) keyframe's index. */
#define SLOTS_PER_PHASE ((int32_t)BQ_STATE_STATE_COUNT * 3)
static int32_t slot_of(int32_t variant, int32_t phase, int32_t state, int32_t stage)
{
    return (variant * 7 + phase - 1) * SLOTS_PER_PHASE + state * 3 + stage;
}

/* The gait variant of env step `step` (GaitTable.cycle): its start cycle, or the gait's own. */
static int32_t variant_of(const sim2d_fixed_walk *w, int32_t step)
{
    const int32_t cycle = (step > 0 ? step - 1 : 0) / 6;
    return cycle < w->variants - 1 ? cycle : w->variants - 1;
}

/* The rows of noise the next phases need: up to chunk_phases of them, within max_steps. */
static int32_t noise_rows_ahead(const sim2d_fixed_walk *w)
{
    int32_t rows = 0, phase = w->phase;
    for (int32_t k = 0; k < w->chunk_phases && w->steps + k < w->max_steps; k++) {
        rows += w->phase_cycles[7 * variant_of(w, w->env_steps + k) + phase - 1];
        phase = phase == 7 ? 2 : phase + 1;
    }
    return rows;
}

int32_t sim2d_walk_fixed(sim2d_model *m, sim2d_fixed_walk *w)
{
    double *const model_noise = m->noise_z;
    int32_t status = SIM2D_WALK_DONE;
    while (w->steps < w->max_steps && !w->fallen && !w->crossed) {
        const int32_t v = variant_of(w, w->env_steps);
        const int32_t *cycles_of = w->phase_cycles + 7 * v;
        const int32_t phase = w->phase, cycles = cycles_of[phase - 1];
        const int32_t slot = slot_of(v, phase, w->state, w->stage);
        if (!w->slot_filled[slot]) { w->miss_slot = slot; status = SIM2D_NEED_GOALS; break; }
        if (w->noisy && w->noise_next + cycles > w->noise_rows) {
            w->noise_want = noise_rows_ahead(w);
            status = SIM2D_NEED_NOISE;
            break;
        }
        if (sim2d_set_goals(m, w->slot_goals + 18 * (int64_t)slot) >= 0) { w->miss_slot = slot; status = SIM2D_BAD_GOAL; break; }
        if (w->every_phase) w->slot_filled[slot] = 0;
        m->noise_z = w->noise + 8 * (int64_t)(w->noisy ? w->noise_next : 0);
        const int32_t ran = sim2d_walk(m, cycles, 1);
        if (w->noisy) w->noise_next += ran;
        for (int32_t k = 0; k < ran; k++) {            /* GaitClock.tick, ran times */
            if (++w->cycle_in_phase >= cycles_of[w->phase - 1]) {
                w->cycle_in_phase = 0;
                w->phase = w->phase == 7 ? 2 : w->phase + 1;
            }
        }
        bq_perception_t p;
        perceive_registers(m, &p, &w->stage);
        w->state = p.state;
        w->fallen = p.fallen;
        const double *torso = m->sag.body_floats->arr + m->leg_rows[0][2];
        w->crossed = w->seesaw && !w->fallen && torso[1] - w->start_x_m >= w->finish_m;
        const int32_t i = w->steps;
        w->step_slot[i] = slot; w->step_ran[i] = ran; w->step_phase[i] = phase;
        w->step_state[i] = p.state; w->step_zmp_x[i] = p.zmp.x_dmm; w->step_zmp_y[i] = p.zmp.y_dmm;
        w->step_fallen[i] = p.fallen;
        for (int j = 0; j < 18; j++) w->step_goals[18 * (int64_t)i + j] = w->slot_goals[18 * (int64_t)slot + j];
        w->steps++;
        w->env_steps++;
    }
    m->noise_z = model_noise;
    return status;
}

/* BioloidEnv._goals, bit for bit: theta = the gait's action deltas + the bias rounded half
 * to even (Python's round; nearbyint in the default rounding mode), then the firmware's
 * bq_goal_positions on the slot's (variant, phase) keyframe. */
int32_t sim2d_fill_goals(sim2d_fixed_walk *w, int32_t slot, int32_t action, const double *bias_cdeg)
{
    if (action < 0 || action >= (int32_t)BQ_TABLE_ACTIONS) return 0;
    int32_t theta_cdeg[BQ_TABLE_ELEMENTS];
    for (int k = 0; k < (int)BQ_TABLE_ELEMENTS; k++) {
        const double b = bias_cdeg[k];
        if (!(fabs(b) <= 1e6)) return 0;       /* nan, inf or too large for int32: Python's path */
        theta_cdeg[k] = w->action_delta_cdeg[action * (int32_t)BQ_TABLE_ELEMENTS + k] + (int32_t)nearbyint(b);
    }
    uint16_t goals[18];
    bq_goal_positions(w->keyframes + (slot / SLOTS_PER_PHASE) * 18, theta_cdeg, goals);
    for (int j = 0; j < 18; j++) w->slot_goals[18 * (int64_t)slot + j] = goals[j];
    w->slot_filled[slot] = 1;
    return 1;
}
