/* The robot state's own clock, kept apart from robot.c because both the control cycle and the
 * PING answer (requests.c) bring it up to date. */
#include "robot_state.h"

uint32_t bq_robot_uptime_ms(struct bq_robot *r)
{
    const uint32_t now = r->hal->micros(r->hal->ctx);
    const uint32_t elapsed_us = now - r->last_us + r->uptime_rem_us; /* unsigned: wraps correctly */
    r->last_us = now;
    r->uptime_ms += elapsed_us / 1000u;
    r->uptime_rem_us = elapsed_us % 1000u;
    return r->uptime_ms;
}
