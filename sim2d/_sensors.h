/* The types and entry points of _sensors.c. This file is both the C header and, read as
 * text by _accel.py, cffi's cdef: so plain declarations only, no preprocessor lines. */
typedef struct { double x, y; } vec2;                         /* cpVect */
typedef struct { int num; int max; double *arr; } pm_floats;  /* pymunk pmFloatArray */
typedef struct { int num; int max; uintptr_t *arr; } pm_ints; /* pymunk pmIntArray */
typedef void (*space_step_fn)(void *space, double dt);
typedef void (*space_each_fn)(void *space, void *iter, void *data);
typedef void (*set_anchor_fn)(void *constraint, vec2 anchor);
typedef void (*set_angle_fn)(void *constraint, double angle);

/* One servo's joint in one plane (sim2d.model.Plane.servo): a GearJoint whose phase is the
 * goal angle, or (band) a RotaryLimitJoint whose min..max is the goal -+ half_play_rad. */
typedef struct {
    void *joint;
    int32_t band;
    double sign, offset_counts, half_play_rad;
} sim2d_servo;

typedef struct {
    void *space;
    pm_floats *body_floats; pm_ints *body_ints; void *body_data;
    pm_floats *arb_floats; pm_ints *arb_ints; void *arb_data;
    int32_t arb_stride;         /* floats per arbiter record */
    int32_t arb_int_stride;     /* ints per arbiter record: body a, body b, contact count */
    int32_t foot_row[2];        /* index of each foot's record in the body floats */
    uintptr_t foot_id[2];
    double sole_half_m;
} sim2d_plane;

typedef struct {
    sim2d_plane sag, lat;
    space_step_fn step; space_each_fn each_body, each_arbiter; set_anchor_fn set_anchor_a;
    void *body_iter, *arb_iter;
    void *ankle_pivot[2];       /* lateral plane's leg-foot pivots */
    double lateral_length[2];
    int32_t leg_rows[2][3];     /* sagittal rows of thigh, foot, torso per side */
    double thigh_m;
    int32_t substeps;
    double dt;
    double noise_scale_mN[8];   /* per force sensor: noise = scale * z, z ~ N(0, 1) */
    double *noise_z;            /* the period's 8 draws of z (a row of the model's numpy buffer) */
    double gain[8], offset_mN[8];  /* per force sensor: reading = gain * (force + noise) + offset */
    int32_t quantum_mN, saturated_mN;
    double pitch_offset_rad, cdeg_per_rad;
    int32_t min_support_load_mN, fall_tilt_cdeg;   /* the fall rule of sim2d.model.fallen_by_registers */
    int32_t forces_mN[8], pitch[2], roll[2];
    set_angle_fn set_gear_phase, set_limit_min, set_limit_max;
    double centre_count, rad_per_count;
    int32_t servo_planes[18];   /* planes servo i moves: 0, 1 or 2 (sagittal first) */
    sim2d_servo servo[18][2];
    int32_t goals[18];          /* the goals the joints were last set to (AX-12 counts) */
} sim2d_model;

void sim2d_registers(sim2d_model *m);
void sim2d_period(sim2d_model *m);
int32_t sim2d_walk(sim2d_model *m, int32_t cycles, int32_t stop_at_fall);
int32_t sim2d_set_goals(sim2d_model *m, const int32_t *goals);

/* A greedy walk in C (BioloidEnv.walk_fixed on the C path): the env steps of a policy that is
 * fixed for the walk, phase after phase, until a fall, the seesaw's far end or max_steps. The
 * policy's goals come from Python, per slot ((variant * 7 + phase - 1) * STATE_COUNT + state)
 * * 3 + stage: sim2d_walk_fixed returns SIM2D_NEED_GOALS with miss_slot when it meets an empty
 * one, SIM2D_NEED_NOISE with noise_want (the rows of the next phases) when the noise rows run
 * out, and is called again to go on. With every_phase a slot is emptied once its phase has
 * taken its goals, so the policy is asked at every phase (a learner's episode). A variant is
 * a gait cycle with its own phase cycles (GaitTable.start's, then the gait's own, the last). */
enum { SIM2D_WALK_DONE = 0, SIM2D_NEED_GOALS = 1, SIM2D_NEED_NOISE = 2, SIM2D_BAD_GOAL = 3 };

typedef struct {
    int32_t variants;
    const int32_t *phase_cycles;     /* variants x 7 */
    int32_t *slot_goals;             /* slots x 18 */
    const uint16_t *keyframes;       /* variants x 7 x 18: each phase's keyframe (counts) */
    const int32_t *action_delta_cdeg;    /* 16 x 7: the gait's paradigm actions (Eq. 3) */
    uint8_t *slot_filled;            /* slots */
    int32_t miss_slot;
    double *noise;                   /* rows of 8 standard normal draws (zeros when not noisy) */
    int32_t noisy, noise_next, noise_rows, noise_want, chunk_phases;
    int32_t every_phase;             /* 1: a slot's goals serve one phase (a policy that learns) */
    int32_t max_steps, steps;        /* phases of this walk: the most, and so far */
    int32_t env_steps;               /* the env's steps before the next phase (picks the variant) */
    int32_t phase, cycle_in_phase;   /* the gait clock (bipedq_core.chain.GaitClock) */
    int32_t state, stage;            /* the last registers' perception: state and seesaw stage */
    int32_t fallen, crossed;
    int32_t seesaw;
    double finish_m, start_x_m;      /* the seesaw's far end; the torso's x when built */
    /* per phase walked: its slot, control cycles run, phase, and the perception after it */
    int32_t *step_slot, *step_ran, *step_phase, *step_state, *step_zmp_x, *step_zmp_y, *step_fallen;
    int32_t *step_goals;             /* per phase walked: the 18 goals it ran */
} sim2d_fixed_walk;

int32_t sim2d_walk_fixed(sim2d_model *m, sim2d_fixed_walk *w);
/* Fill a slot with the goals of a paradigm action and its bias (cdeg, 7 doubles): 1; or 0,
 * filling nothing, for an action outside 0..15 or a bias not finite or beyond 1e6 cdeg. */
int32_t sim2d_fill_goals(sim2d_fixed_walk *w, int32_t slot, int32_t action, const double *bias_cdeg);
