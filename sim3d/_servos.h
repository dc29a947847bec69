/* sim3d's servo bank and foot boards in C: the cffi declarations (this file is also the cdef).
 * The arithmetic is Bioloid3D's Python path's, in the same order, so both give bit-identical
 * runs (sim3d/tests/test_sim3d_model.py compares them). */
typedef void (*sim3d_mj_step_fn)(const void *m, void *d);
typedef struct {
    sim3d_mj_step_fn step;   /* MuJoCo's mj_step */
    const void *m;           /* mjModel * */
    void *d;                 /* mjData * */
    const double *q;         /* the servo hinges' qpos, tree order */
    double *torque;          /* their actuators' ctrl */
    const double *gain;      /* the AX-12's reading gain per slot, counts/rad */
    const double *goal_index;
    const double *table;     /* the torque tables, rows in tree order, flattened */
    long long table_size;
    int n;
} sim3d_servos;
void sim3d_servo_steps(const sim3d_servos *s, int steps);
typedef struct {
    const double *sd;        /* sensordata: 8 touch, then the feet's frame x and y axes */
    const double *gain_mN_per_N, *offset_mN, *gain, *noise;
    int ideal, noisy, vertical;
    double saturated_mN, cdeg_per_rad;
    long long mN[8], pitch[2], roll[2];
} sim3d_boards;
void sim3d_read_boards(sim3d_boards *b);
